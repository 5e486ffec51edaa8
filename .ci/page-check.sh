#!/usr/bin/env bash
# The browser check of a run's report page: installs Debian's chromium if it is missing, then
# renders RUN_DIR/index.html headless and checks the screenshot, the DOM and the net log
# (.ci/page_check.py says what). Fails, never skips, when chromium cannot be had or a check fails.
#   bash .ci/page-check.sh RUN_DIR      (default out/disturbance)
set -euo pipefail
cd "$(dirname "$0")/.."
run_dir="${1:-out/disturbance}"
if ! command -v chromium >/dev/null 2>&1; then
  echo "page check: installing Debian's chromium"
  start=$(date +%s)
  if [ "$(id -u)" -eq 0 ]; then sudo=(); else sudo=(sudo); fi
  export DEBIAN_FRONTEND=noninteractive
  "${sudo[@]}" apt-get update -qq
  "${sudo[@]}" apt-get install -y -qq chromium >/dev/null
  echo "page check: chromium installed in $(( $(date +%s) - start )) s"
fi
if ! command -v chromium >/dev/null 2>&1; then
  echo "page check FAILED: chromium is still missing after apt-get install -y chromium" >&2
  exit 1
fi
echo "page check: $(chromium --version 2>/dev/null)"
python3 .ci/page_check.py "$run_dir"
