#!/usr/bin/python3
"""A Modbus TCP server that serves a recorded run, for the live tests (docs/live.md "Test server").

Run with /usr/bin/python3 (Debian 12: python3-pymodbus 3.0.0rc1, python3-serial,
python3-serial-asyncio). It listens on 127.0.0.1, on an ephemeral port unless
--port is given, and writes the port to --port-file (atomically: .partial,
then rename) once it listens.

What it serves: the rows of --record (a timeseries.csv, columns by role as
supervisor/record_reader.h's DefaultReplayColumns: t_s, r_c, y_meas_c, ...),
each role's value encoded into registers as --tags (a tag map,
docs/live.md "Tag map") says, exactly as live/registers.h does: integer types
raw = round-half-even((v - offset) / scale) saturated at the type's range (NaN
is raw 0); float32 the nearest float (beyond the float range: infinity); a
16-bit word's bytes swapped for byte_order "swapped"; the low word first for
word_order "low_first". The mode role has no column: it serves the first of
its good_values.

Lock-step: the served row advances by one each time a request reads a
register of the --advance-on role (y by default); the first such request
serves row --start-row (0 by default), and every request serves the current
row. A client that reads the advance role first in each poll (the Modbus
source does: live/modbus_source.cc) and every tag once per poll sees one
row per poll, in order, whatever the timing. After the last row (or --rows
N rows) the next advance ends the server (exit status 0).

Every request is counted by function code, writes included (refused with
exception 0x01, illegal function, as is every function but 0x03 and 0x04);
the counts go to --counts-file as JSON {"by_function": {"3": n, ...},
"requests": n, "row": r} (atomically) after every request and at exit.

Faults (rows are the record's 0-based data rows; A:B is inclusive):
  --stall-at-row N --stall-s S     when row N is first served, no response to
                                   anything for S s (requests are answered
                                   late, once the stall ends); once
  --exception-rows A:B --exception-code C [--exception-role ROLE]
                                   in rows A..B every read (or only those of
                                   ROLE's registers) gets exception C
  --freeze ROLE:FROM_ROW           ROLE's registers keep the value of FROM_ROW
  --out-of-range ROLE:A:B:VALUE    in rows A..B, ROLE serves VALUE (the mode
                                   role too: a bad mode word)
  --garbage-unit                   short for --garbage-kind unit (every row
                                   unless --garbage-rows)
  --garbage-rows A:B --garbage-kind unit|length|function
                                   in rows A..B the responses are malformed:
                                   another unit id, a byte count 2 short of
                                   the registers asked for, or the other read
                                   function code (0x03 for 0x04 and back).
                                   libmodbus 3.1.6 does not check the unit id
                                   of a TCP response: "unit" is not detected
                                   (docs/live.md "The Modbus source")
SIGTERM or SIGINT: the counts are written and the server exits with 0.
"""

import argparse
import logging
import asyncio
import csv
import json
import math
import os
import signal
import struct
import sys
import tomllib

from pymodbus import register_read_message
from pymodbus.datastore import ModbusServerContext
from pymodbus.pdu import ExceptionResponse
from pymodbus.server.async_io import ModbusConnectedRequestHandler, ModbusTcpServer

# The replay's column of each role (supervisor/record_reader.cc DefaultReplayColumns).
COLUMNS = {
    "t": "t_s",
    "r": "r_c",
    "y": "y_meas_c",
    "x2": "x2_meas_c",
    "t_in": "t_in_meas_c",
    "tgt": "tgt_meas_c",
    "steam_flow": "steam_flow_meas_kg_s",
    "u": "u_cmd_kg_s",
}
RAW_RANGE = {
    "int16": (-32768, 32767),
    "uint16": (0, 65535),
    "int32": (-2147483648, 2147483647),
    "uint32": (0, 4294967295),
}
FLT_MAX = struct.unpack(">f", b"\x7f\x7f\xff\xff")[0]
READ_FUNCTIONS = (3, 4)
TABLE_OF_FUNCTION = {3: "holding", 4: "input"}


def swap(word):
    return ((word >> 8) | (word << 8)) & 0xFFFF


def encode(tag, value):
    """The registers of `value` for `tag` (live/registers.cc EncodeTag)."""
    scale = tag.get("scale", 1.0)
    offset = tag.get("offset", 0.0)
    typ = tag["type"]
    x = (value - offset) / scale
    if typ == "float32":
        if math.isfinite(x) and abs(x) > FLT_MAX:
            x = math.copysign(math.inf, x)
        bits = struct.unpack(">I", struct.pack(">f", x))[0]
    else:
        lo, hi = RAW_RANGE[typ]
        raw = 0 if math.isnan(x) else (lo if x == -math.inf else hi if x == math.inf else round(x))
        raw = min(max(raw, lo), hi)
        bits = raw & (0xFFFF if typ in ("int16", "uint16") else 0xFFFFFFFF)
    swapped = tag.get("byte_order", "big") == "swapped"
    if typ in ("int16", "uint16"):
        words = [bits]
    else:
        hi_w, lo_w = bits >> 16, bits & 0xFFFF
        words = [hi_w, lo_w] if tag.get("word_order", "high_first") == "high_first" else [lo_w, hi_w]
    return [swap(w) if swapped else w for w in words]


def register_count(tag):
    return 1 if tag["type"] in ("int16", "uint16") else 2


def parse_range(text, what):
    try:
        a, b = (int(p) for p in text.split(":"))
    except ValueError:
        sys.exit(f"modbus_test_server: {what} must be A:B (rows), got '{text}'")
    return a, b


def write_atomically(path, text):
    partial = path + ".partial"
    with open(partial, "w", encoding="utf-8") as f:
        f.write(text)
    os.replace(partial, path)


class State:
    """The record, the tag map, the served row, the counts and the faults."""

    def __init__(self, args):
        with open(args.tags, "rb") as f:
            self.tags = tomllib.load(f)["tags"]
        self.rows = []
        with open(args.record, newline="", encoding="utf-8") as f:
            for row in csv.DictReader(f):
                self.rows.append(row)
        if args.rows is not None:
            self.rows = self.rows[: args.start_row + args.rows]
        if args.start_row >= len(self.rows):
            sys.exit(f"modbus_test_server: --start-row {args.start_row} past the record's {len(self.rows)} rows")
        self.args = args
        self.row = args.start_row - 1  # the first advance serves start_row
        self.by_function = {}
        self.requests = 0
        self.stalled = False
        self.stall_until = 0.0
        # (unit, table) -> {address: (role, word index)}
        self.layout = {}
        for role, tag in self.tags.items():
            key = (tag.get("unit_id", 1), tag["table"])
            for i in range(register_count(tag)):
                self.layout.setdefault(key, {})[tag["address"] + i] = (role, i)
        self.advance_role = args.advance_on
        if self.advance_role not in self.tags:
            sys.exit(f"modbus_test_server: --advance-on {self.advance_role}: the map has no such role")
        self.freeze = None
        if args.freeze:
            role, from_row = args.freeze.split(":")
            self.freeze = (role, int(from_row))
        self.out_of_range = None
        if args.out_of_range:
            role, a, b, value = args.out_of_range.split(":")
            self.out_of_range = (role, int(a), int(b), float(value))
        self.exception_rows = parse_range(args.exception_rows, "--exception-rows") if args.exception_rows else None
        self.garbage_rows = parse_range(args.garbage_rows, "--garbage-rows") if args.garbage_rows else None

    def value(self, role, row):
        tag = self.tags[role]
        if self.out_of_range and self.out_of_range[0] == role and self.out_of_range[1] <= row <= self.out_of_range[2]:
            return self.out_of_range[3]
        if role == "mode":
            return float(tag["good_values"][0])
        if self.freeze and self.freeze[0] == role and row >= self.freeze[1]:
            row = self.freeze[1]
        return float(self.rows[row][COLUMNS[role]])

    def words(self, unit, table, address, count):
        row = max(self.row, 0)
        cells = self.layout.get((unit, table), {})
        out = []
        cache = {}
        for a in range(address, address + count):
            if a not in cells:
                out.append(0)
                continue
            role, i = cells[a]
            if role not in cache:
                cache[role] = encode(self.tags[role], self.value(role, row))
            out.append(cache[role][i])
        return out

    def reads_role(self, unit, table, address, count, role):
        tag = self.tags[role]
        if tag.get("unit_id", 1) != unit or tag["table"] != table:
            return False
        return address < tag["address"] + register_count(tag) and tag["address"] < address + count

    def in_rows(self, rows):
        return rows is not None and rows[0] <= self.row <= rows[1]

    def write_counts(self):
        if not self.args.counts_file:
            return
        text = json.dumps({"by_function": {str(k): v for k, v in sorted(self.by_function.items())},
                           "requests": self.requests, "row": self.row})
        write_atomically(self.args.counts_file, text)


class Handler(ModbusConnectedRequestHandler):
    """Counts every request, serves reads from the State, injects the faults."""

    state = None  # set in main
    stop = None   # an asyncio.Event: the record is over

    def execute(self, request, *addr):
        st = self.state
        fc = request.function_code
        st.by_function[fc] = st.by_function.get(fc, 0) + 1
        st.requests += 1
        if fc not in READ_FUNCTIONS:
            st.write_counts()
            response = ExceptionResponse(fc, 0x01)
            return self.reply(request, response)
        table = TABLE_OF_FUNCTION[fc]
        unit, address, count = request.unit_id, request.address, request.count
        if st.reads_role(unit, table, address, count, st.advance_role):
            if st.row + 1 >= len(st.rows):
                st.write_counts()
                self.stop.set()
                return None
            st.row += 1
        st.write_counts()
        loop = asyncio.get_running_loop()
        now = loop.time()
        if st.args.stall_at_row is not None and not st.stalled and st.row == st.args.stall_at_row:
            st.stalled = True
            st.stall_until = now + st.args.stall_s
        if now < st.stall_until:
            # Answered late: a client that gave up meanwhile sees a stale response.
            response = self.build(request, unit, table, address, count)
            loop.call_at(st.stall_until, self.reply, request, response)
            return None
        return self.reply(request, self.build(request, unit, table, address, count))

    def build(self, request, unit, table, address, count):
        st = self.state
        if st.in_rows(st.exception_rows):
            role = st.args.exception_role
            if role is None or st.reads_role(unit, table, address, count, role):
                return ExceptionResponse(request.function_code, st.args.exception_code)
        if not (1 <= count <= 125) or address + count > 65536:
            return ExceptionResponse(request.function_code, 0x03)
        if unit not in {t.get("unit_id", 1) for t in st.tags.values()}:
            return ExceptionResponse(request.function_code, 0x0B)  # gateway target failed to respond
        request_words = st.words(unit, table, address, count)
        response = type(request).__name__.replace("Request", "Response")
        return getattr(register_read_message, response)(request_words)

    def reply(self, request, response):
        if self.transport is None or self.transport.is_closing():
            return None
        response.transaction_id = request.transaction_id
        response.unit_id = request.unit_id
        packet = bytearray(self.framer.buildPacket(response))
        st = self.state
        if st.in_rows(st.garbage_rows):
            kind = st.args.garbage_kind
            if kind == "unit":
                packet[6] = (packet[6] + 1) & 0xFF
            elif kind == "function":
                packet[7] = 0x03 if packet[7] == 0x04 else 0x04
            elif kind == "length" and len(packet) > 9:
                packet[8] = (packet[8] - 2) & 0xFF  # the byte count says 2 fewer than asked for (and follow)
        self.transport.write(bytes(packet))
        return None


async def serve(args):
    state = State(args)
    Handler.state = state
    Handler.stop = asyncio.Event()
    units = {tag.get("unit_id", 1) for tag in state.tags.values()}
    # A server context per unit id of the map; the reads never reach it
    # (Handler.build answers them), it only makes pymodbus accept the unit ids.
    context = ModbusServerContext(slaves={u: None for u in units}, single=False)
    server = ModbusTcpServer(context, address=("127.0.0.1", args.port), handler=Handler,
                             allow_reuse_address=True)
    task = asyncio.create_task(server.serve_forever())
    await server.serving
    port = server.server.sockets[0].getsockname()[1]
    state.write_counts()
    if args.port_file:
        write_atomically(args.port_file, f"{port}\n")
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(sig, Handler.stop.set)
    await Handler.stop.wait()
    state.write_counts()
    for handler in list(server.active_connections.values()):
        handler.transport.close()
    await server.server_close()
    task.cancel()
    try:
        await task
    except asyncio.CancelledError:
        pass


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--record", required=True, help="timeseries.csv to serve")
    p.add_argument("--tags", required=True, help="tag map (TOML) saying where each role's registers are")
    p.add_argument("--port", type=int, default=0, help="TCP port (0: ephemeral)")
    p.add_argument("--port-file", help="written with the port once listening")
    p.add_argument("--counts-file", help="JSON request counts by function code")
    p.add_argument("--advance-on", default="y", help="role whose read advances the row (default y)")
    p.add_argument("--start-row", type=int, default=0, help="the first row served")
    p.add_argument("--rows", type=int, help="serve this many rows, then exit")
    p.add_argument("--stall-at-row", type=int)
    p.add_argument("--stall-s", type=float, default=2.0)
    p.add_argument("--exception-rows")
    p.add_argument("--exception-code", type=lambda s: int(s, 0), default=0x02)
    p.add_argument("--exception-role")
    p.add_argument("--freeze")
    p.add_argument("--out-of-range")
    p.add_argument("--garbage-rows")
    p.add_argument("--garbage-kind", choices=("unit", "length", "function"), default="unit")
    p.add_argument("--garbage-unit", action="store_true",
                   help="every response (or those of --garbage-rows) names another unit id")
    args = p.parse_args()
    # pymodbus logs every client that goes away as an error: the tests drop
    # connections on purpose.
    logging.getLogger("pymodbus").setLevel(logging.CRITICAL)
    if args.garbage_unit:
        args.garbage_kind = "unit"
        if args.garbage_rows is None:
            args.garbage_rows = f"0:{2**31}"
    asyncio.run(serve(args))


if __name__ == "__main__":
    main()
