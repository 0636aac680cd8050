#!/usr/bin/python3
"""PyTorch side of bench/lstm_bench.cc: the same network, same sizes, one thread.

  LSTM(4->50) -> Dropout(0.2) -> LSTM(50->25) -> Dropout(0.2) -> Linear(25->3) on the last step,
  float64, batch_first.

Measures (1) eval-mode batch-1 inference of one 30-step window under
torch.no_grad() and (2) training throughput at batch 64 (forward with dropout,
MSE, backward, Adam lr 1e-3). Prints the median over repetitions.

  /usr/bin/python3 bench/lstm_torch_reference.py [--repetitions 10]

Needs Debian's python3-torch (PyTorch 1.13).
"""
import argparse
import statistics
import time

import torch
from torch import nn


class GainScheduler(nn.Module):
    def __init__(self, dropout=0.2):
        super().__init__()
        self.lstm1 = nn.LSTM(4, 50, batch_first=True)
        self.drop1 = nn.Dropout(dropout)
        self.lstm2 = nn.LSTM(50, 25, batch_first=True)
        self.drop2 = nn.Dropout(dropout)
        self.dense = nn.Linear(25, 3)

    def forward(self, x):
        h, _ = self.lstm1(x)
        h, _ = self.lstm2(self.drop1(h))
        return self.dense(self.drop2(h[:, -1, :]))


def time_per_call(fn, min_time_s, clock=time.perf_counter):
    """Seconds per call of fn on `clock`, from as many calls as fit in min_time_s of it."""
    for _ in range(20):
        fn()
    calls, start = 0, clock()
    while True:
        fn()
        calls += 1
        elapsed = clock() - start
        if elapsed >= min_time_s:
            return elapsed / calls


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repetitions", type=int, default=10)
    parser.add_argument("--min-time", type=float, default=0.5, help="seconds per repetition")
    args = parser.parse_args()

    torch.set_num_threads(1)
    torch.manual_seed(1)
    net = GainScheduler().double()

    window = torch.randn(1, 30, 4, dtype=torch.float64)
    net.eval()

    def infer():
        with torch.no_grad():
            return net(window)

    infer_us = [1e6 * time_per_call(infer, args.min_time) for _ in range(args.repetitions)]
    # CPU time of this thread, as Google Benchmark's "CPU" column: on a shared
    # machine wall time also counts the time other processes held the core.
    infer_cpu_us = [1e6 * time_per_call(infer, args.min_time, time.thread_time) for _ in range(args.repetitions)]

    batch = 64
    x = torch.randn(batch, 30, 4, dtype=torch.float64)
    y = torch.randn(batch, 3, dtype=torch.float64)
    net.train()
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    loss_fn = nn.MSELoss()

    def train_step():
        opt.zero_grad()
        loss = loss_fn(net(x), y)
        loss.backward()
        opt.step()

    train_sps = [batch / time_per_call(train_step, args.min_time) for _ in range(args.repetitions)]

    print(f"torch {torch.__version__}, threads {torch.get_num_threads()}, float64")
    print(f"batch-1 inference, 30-step window: median {statistics.median(infer_us):.1f} us "
          f"(min {min(infer_us):.1f}, max {max(infer_us):.1f}) over {args.repetitions} repetitions")
    print(f"batch-1 inference, 30-step window, thread CPU time: median {statistics.median(infer_cpu_us):.1f} us "
          f"(min {min(infer_cpu_us):.1f}, max {max(infer_cpu_us):.1f})")
    print(f"training, batch 64: median {statistics.median(train_sps):.0f} samples/s "
          f"(min {min(train_sps):.0f}, max {max(train_sps):.0f})")


if __name__ == "__main__":
    main()
