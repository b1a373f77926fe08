#!/usr/bin/env bash
# Install the AVR toolchain and emulator that build and test the serial DAQ firmware
# (firmware/serial_daq): gcc-avr, avr-libc, simavr from Debian's packages.  Idempotent: does
# nothing when they are already there.  Installing needs root (CI runs as root); elsewhere it
# says what is missing and exits 0, and the firmware tests fail with that reason.
set -uo pipefail
PKGS=(gcc-avr avr-libc binutils-avr simavr libsimavr-dev libelf-dev pkg-config)

have_all() {
  command -v avr-gcc >/dev/null 2>&1 && command -v simavr >/dev/null 2>&1 \
    && [ -f /usr/lib/avr/include/avr/io.h ] && pkg-config --exists simavr 2>/dev/null
}

if have_all; then
  exit 0
fi
if [ "$(id -u)" != 0 ]; then
  echo "setup_avr: avr-gcc/simavr missing and not root: run 'sudo apt-get install" \
    "${PKGS[*]}'; the firmware tests fail until then" >&2
  exit 0
fi
if ! command -v apt-get >/dev/null 2>&1; then
  echo 'setup_avr: no apt-get on this machine; the firmware tests will fail' >&2
  exit 0
fi
echo "setup_avr: installing ${PKGS[*]}"
export DEBIAN_FRONTEND=noninteractive
if ! apt-get install -y -q --no-install-recommends "${PKGS[@]}" >/tmp/setup_avr.log 2>&1; then
  apt-get update -q >>/tmp/setup_avr.log 2>&1 || true
  if ! apt-get install -y -q --no-install-recommends "${PKGS[@]}" >>/tmp/setup_avr.log 2>&1; then
    echo 'setup_avr: apt-get install failed (see /tmp/setup_avr.log); the firmware tests' \
      'will fail' >&2
    exit 0
  fi
fi
have_all || echo 'setup_avr: toolchain incomplete after install; see /tmp/setup_avr.log' >&2
exit 0
