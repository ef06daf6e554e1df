#!/usr/bin/env bash
# Installs Debian's headless Chromium and its WebDriver when missing (the
# browser tests drive them; nothing downloads a browser at run time).
set -euo pipefail
if ! command -v chromium >/dev/null || ! command -v chromedriver >/dev/null; then
  echo "installing chromium and chromium-driver"
  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver && apt-get clean) >/dev/null
fi
