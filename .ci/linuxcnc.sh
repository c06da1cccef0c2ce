# Sourced by .ci/run: LinuxCNC's own G-code interpreter (rs274, Debian's linuxcnc-uspace, about
# 80 MB and a minute), against which tests/test_gcode_vs_linuxcnc.py checks the reader's moves.
# Best effort: where the package cannot be installed, that test says it is skipped and why.
if ! command -v rs274 >/dev/null 2>&1; then
    as_root() { if [ "$(id -u)" = 0 ]; then "$@"; else sudo "$@"; fi; }
    (as_root apt-get update -qq && DEBIAN_FRONTEND=noninteractive \
        as_root apt-get install -y -qq --no-install-recommends linuxcnc-uspace >/dev/null) \
        || echo "linuxcnc-uspace not installed: the rs274 comparison will be skipped"
fi
