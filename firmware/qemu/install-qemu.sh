#!/usr/bin/env bash
# Installs qemu-system-arm and qemu-system-riscv32 (Debian packages qemu-system-arm and
# qemu-system-misc) if they are missing. Run as root.
#
# The plain `apt-get install -y qemu-system-arm qemu-system-misc` is tried first. On machine images
# that ship qemu-utils from bookworm-backports (10.x), bookworm's qemu-system-common 7.2 is refused
# ("qemu-utils : Breaks: qemu-system-common (< 1:8.0)"); then the same packages are taken from
# bookworm-backports, matching the installed qemu-utils, through a temporary source list (the
# machine's apt configuration is left unchanged).
set -euo pipefail

have() { command -v qemu-system-arm >/dev/null 2>&1 && command -v qemu-system-riscv32 >/dev/null 2>&1; }
if have; then
  exit 0
fi
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
if apt-get install -y -qq --no-install-recommends qemu-system-arm qemu-system-misc >/tmp/qemu-install.log 2>&1; then
  :
else
  echo "install-qemu: plain install failed (see below); trying bookworm-backports" >&2
  tail -3 /tmp/qemu-install.log >&2 || true
  src=$(mktemp -d)
  for f in /etc/apt/sources.list.d/*.sources /etc/apt/sources.list.d/*.list; do
    [ -f "$f" ] && cp "$f" "$src/"
  done
  cat > "$src/nanompc-backports.sources" <<'SRC'
Types: deb
URIs: http://deb.debian.org/debian
Suites: bookworm-backports
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg
SRC
  opts=(-o "Dir::Etc::SourceParts=$src" -o "Dir::Etc::SourceList=/etc/apt/sources.list")
  [ -f /etc/apt/sources.list ] || opts=(-o "Dir::Etc::SourceParts=$src" -o "Dir::Etc::SourceList=/dev/null")
  apt-get "${opts[@]}" update -qq
  apt-get "${opts[@]}" install -y -qq --no-install-recommends -t bookworm-backports \
    qemu-system-arm qemu-system-misc >/tmp/qemu-install.log 2>&1 || { tail -20 /tmp/qemu-install.log >&2; exit 1; }
  rm -rf "$src"
  apt-get update -qq || true
fi
have || { echo "install-qemu: qemu-system-arm/riscv32 still missing" >&2; exit 1; }
qemu-system-arm --version | head -1
