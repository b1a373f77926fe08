#!/usr/bin/env bash
# Install the headless browser the console's browser tests drive: Debian's chromium and
# chromium-driver (/usr/bin/chromium, /usr/bin/chromedriver).  Idempotent; never fails
# the set-up: where it cannot install (not root, no apt-get, no package index) it says so
# and the browser tests fail with that reason.
set -uo pipefail
if command -v chromium >/dev/null 2>&1 && command -v chromedriver >/dev/null 2>&1; then
  exit 0
fi
if ! command -v apt-get >/dev/null 2>&1; then
  echo 'setup_browser: no apt-get here; the console browser tests will fail' >&2
  exit 0
fi
if [ "$(id -u)" != 0 ]; then
  echo 'setup_browser: not root, cannot apt-get install chromium chromium-driver;' \
       'the console browser tests will fail' >&2
  exit 0
fi
echo 'setup_browser: installing chromium and chromium-driver (apt)'
export DEBIAN_FRONTEND=noninteractive
if ! { apt-get update -qq && apt-get install -y -qq --no-install-recommends \
         chromium chromium-driver; } >/tmp/airgait-setup-browser.log 2>&1; then
  echo 'setup_browser: apt-get install chromium chromium-driver failed (see' \
       '/tmp/airgait-setup-browser.log); the console browser tests will fail' >&2
fi
exit 0
