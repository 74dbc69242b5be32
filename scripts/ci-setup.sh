#!/usr/bin/env bash
# Installs what tests need and pip cannot give, from Debian:
# - Chromium at /usr/bin/chromium for the dashboard's browser test (Playwright drives it through
#   executable_path; `playwright install`, a browser download, is never used);
# - avr-gcc and avr-libc, to compile the firmware sketch for the ATmega2560 in the firmware tests;
# - opencv-doc, for examples/data/vtest.avi: real video of people walking, which the person detector's test
#   and benchmark count against hand labels (tests/data/vtest);
# - ROS 1 (ros-core, rospy, rosbag and the message packages), for `forestnav ros`/`ros-sim` against a
#   real roscore (tests/ros, run by `make ros` in a venv that sees Debian's /usr/bin/python3 packages).
set -euo pipefail
ROS_PACKAGES=(ros-core python3-rospy python3-rosbag python3-rostopic python3-sensor-msgs python3-geometry-msgs
  python3-nav-msgs python3-visualization-msgs python3-diagnostic-msgs python3-std-srvs python3-tf2-ros)
need=()
[ -x /usr/bin/chromium ] || need+=(chromium fonts-dejavu-core)
command -v avr-gcc >/dev/null && [ -f /usr/lib/avr/include/avr/wdt.h ] || need+=(gcc-avr avr-libc)
[ -f /usr/share/doc/opencv-doc/examples/data/vtest.avi ] || need+=(opencv-doc)
command -v roscore >/dev/null && /usr/bin/python3 -c "import rospy, rosbag, tf2_ros, visualization_msgs.msg, \
diagnostic_msgs.msg, std_srvs.srv, nav_msgs.msg" 2>/dev/null || need+=("${ROS_PACKAGES[@]}")
if [ ${#need[@]} -eq 0 ]; then
  echo "ci-setup: chromium, avr-gcc, opencv-doc and ROS 1 already installed"
  exit 0
fi
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${need[@]}" >/dev/null
echo "ci-setup: installed ${need[*]}"
