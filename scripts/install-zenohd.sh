#!/usr/bin/env bash
# Installs the Zenoh router `zenohd` 1.10.2 (the version of the zenoh crate this workspace
# uses) with `cargo install --locked zenohd@1.10.2`, unless `zenohd --version` (on PATH, or
# $WMR_ZENOHD) already reports 1.10.2. The TLS/ACL integration tests (tests/tests/tls_acl.rs,
# tests/tests/netns_zenohd.rs) run this binary; they look for it in $WMR_ZENOHD, then on PATH,
# then in ~/.cargo/bin. The build takes several minutes on a small machine.
#   CARGO_INSTALL_ROOT=DIR scripts/install-zenohd.sh   installs into DIR/bin instead.
set -euo pipefail
want=1.10.2
for z in "${WMR_ZENOHD:-}" "$(command -v zenohd || true)" "$HOME/.cargo/bin/zenohd"; do
    if [ -n "$z" ] && [ -x "$z" ] && "$z" --version 2>/dev/null | grep -qF "$want"; then
        echo "zenohd $want already installed: $z" >&2
        exit 0
    fi
done
echo "installing zenohd $want with cargo install (several minutes)" >&2
# The transports this project uses: tcp (loopback), quic (between machines: mutual TLS 1.3;
# zenoh's tls/ link is unsound in 1.10, docs/deployment.md) and unix sockets. Measured: asking
# for these only did not shorten the build (zenohd's zenoh dependency keeps its defaults).
cargo install --locked "zenohd@$want" --no-default-features \
    --features zenoh/transport_tcp,zenoh/transport_quic,zenoh/transport_unixsock-stream
