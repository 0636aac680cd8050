#!/usr/bin/env bash
# The main job: install what is missing, build in Release, run the paper's
# scenario under every policy (in parallel), print the KPI table; outputs
# under out/paper/ (summary.{json,csv,md}, the report and one folder per run).
# Then the comparison of issue 19 (docs/supervisor.md, "The comparison"):
# every fixed policy and the best arbitrating ones on the paper's scenario
# and the out-of-sample set over seeds 1-10, paired against fixed:pi_tuned,
# with its report and Table 3 under out/table3/; and the PINN's ablation
# (docs/pinn.md, "Ablation: what trains the weights"), one row per policy
# file of scenarios/policies/pinn_ablation/, with its report, under
# out/pinn_ablation/.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/scripts/install-deps.sh"
"$root/scripts/build.sh"
hrsg="${HRSG_BUILD_DIR:-$root/build}/apps/hrsg"
"$hrsg" compare "$root/scenarios/paper_load_ramp_leak.toml" --policies all --out "$root/out/paper"
"$hrsg" compare "$root/scenarios/paper_load_ramp_leak.toml" "$root"/scenarios/out_of_sample/*.toml \
  --policies fixed:pi,fixed:pi_tuned,fixed:pi_paper,fixed:pi_paper_pct,fixed:lstm,fixed:pinn,transient:pinn,simplex:pinn,fault:pinn,transient:pinn+lstm \
  --seeds 1-10 --baseline fixed:pi_tuned --out "$root/out/table3"
a="$root/scenarios/policies/pinn_ablation"
"$hrsg" compare "$root/scenarios/paper_load_ramp_leak.toml" "$root"/scenarios/out_of_sample/*.toml --policies fixed:pinn \
  --policy-file "$a/frozen.toml" --policy-file "$a/no_physics.toml" --policy-file "$a/no_leak.toml" \
  --policy-file "$a/no_physics_no_leak.toml" --policy-file "$a/default.toml" --policy-file "$a/residual_command.toml" \
  --out "$root/out/pinn_ablation"
