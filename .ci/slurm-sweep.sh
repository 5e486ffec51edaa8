#!/usr/bin/env bash
# A sweep as a SLURM job array on a real single-node cluster (.ci/slurm-up.sh starts it):
# `softilc sweep --emit slurm`, `sbatch --wait`, `softilc sweep collect`, and the same sweep
# run here; the collected results must equal the local ones bit for bit (every file but the
# timings: jobs, wall_time, reused and each cell's seconds in summary.json).
set -euo pipefail
cd "$(dirname "$0")/.."
bash .ci/slurm-up.sh
bin=$(realpath "${SOFTILC_BIN:-target/debug/softilc}")
work=$(mktemp -d /tmp/softilc-slurm.XXXXXX)
"$bin" sweep .ci/slurm-sweep.ron --emit slurm "$work/array" --cells-per-task 2
sbatch --wait "$work/array/sweep.sbatch"
"$bin" sweep collect "$work/array"
"$bin" sweep .ci/slurm-sweep.ron --out "$work/local" --quiet
for file in table.md samples.csv index.html histogram-track.svg histogram-track.png; do
  cmp "$work/array/$file" "$work/local/$file"
done
python3 - "$work" <<'PY'
import json, sys
work = sys.argv[1]
def results(folder):
    s = json.load(open(f"{work}/{folder}/summary.json"))
    for key in ("jobs", "wall_time", "reused"):
        s.pop(key)
    for cell in s["cells"]:
        cell.pop("seconds")
    return s
array, local = results("array"), results("local")
mc = array["monte_carlo"][0]
print(f"slurm: {len(array['cells'])} cells collected, {mc['converged']} of {mc['finished']} converged; "
      f"equal to the local sweep: {array == local}")
if not (array["complete"] and len(array["cells"]) >= 8 and array == local):
    sys.exit("the SLURM array's collected sweep differs from the local one, or did not finish")
if not 0 < mc["converged"] < mc["finished"]:
    sys.exit("the check needs cells that converge and cells that do not")
PY
rm -rf "$work"
