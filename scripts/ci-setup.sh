#!/usr/bin/env bash
# Installs what tests need and pip cannot give, from Debian:
# - Chromium at /usr/bin/chromium for the dashboard's browser test (Playwright drives it through
#   executable_path; `playwright install`, a browser download, is never used);
# - avr-gcc and avr-libc, to compile the firmware sketch for the ATmega2560 in the firmware tests.
set -euo pipefail
need=()
[ -x /usr/bin/chromium ] || need+=(chromium fonts-dejavu-core)
command -v avr-gcc >/dev/null && [ -f /usr/lib/avr/include/avr/wdt.h ] || need+=(gcc-avr avr-libc)
if [ ${#need[@]} -eq 0 ]; then
  echo "ci-setup: chromium and avr-gcc already installed"
  exit 0
fi
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${need[@]}" >/dev/null
echo "ci-setup: installed ${need[*]}"
