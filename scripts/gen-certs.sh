#!/usr/bin/env bash
# Test certificates for a Zenoh deployment with mutual TLS and access control
# (docs/deployment.md, deploy/zenoh/).
#
#   scripts/gen-certs.sh DIR [EXTRA_SAN...]
#
# writes into DIR (created if missing; existing files are overwritten):
#   ca.pem, ca.key                  the test CA ("wmr-test-ca") every authorised role is signed by
#   router.pem, router.key          the router's (zenohd's) server certificate, CN "router", SAN
#                                   DNS:localhost, IP:127.0.0.1, and the netns test addresses
#                                   IP:10.231.0.1, IP:10.231.0.2, IP:10.231.1.1 (the netns test:
#                                   router and base, router towards the dashboard), plus any EXTRA_SAN given
#                                   (e.g. DNS:robot.local or IP:192.168.1.20)
#   <role>.pem, <role>.key          one client certificate per role, CN = the role name:
#                                   controller, base-r1, base-r2, planner, dashboard, and
#                                   intruder (same CA, but no permission in the router's ACL)
#   rogue-ca.pem, rogue-ca.key      a second, untrusted CA ("wmr-rogue-ca")
#   rogue.pem, rogue.key            a client certificate signed by the rogue CA (CN "rogue")
#
# The router's ACL (deploy/zenoh/router.json5) names subjects by the CN of their client
# certificate. Keys are EC P-256, certificates valid for 30 days: these are for tests and
# trials only; a fleet uses its own PKI. Needs openssl (installed with apt-get if missing).
# The integration tests call this script at test time into a scratch directory; nothing it
# writes is committed.
set -euo pipefail

if [ $# -lt 1 ]; then
    echo "usage: $0 DIR [EXTRA_SAN...]" >&2
    exit 2
fi
dir=$1
shift

if ! command -v openssl >/dev/null 2>&1; then
    echo "openssl not found: installing it" >&2
    apt-get update && apt-get install -y openssl
fi

mkdir -p "$dir"
cd "$dir"
days=30

key() { openssl ecparam -name prime256v1 -genkey -noout -out "$1.key.tmp" 2>/dev/null \
    && openssl pkcs8 -topk8 -nocrypt -in "$1.key.tmp" -out "$1.key" && rm -f "$1.key.tmp"; }

ca() { # name, CN
    key "$1"
    openssl req -x509 -new -key "$1.key" -sha256 -days "$days" -subj "/CN=$2" \
        -addext "basicConstraints=critical,CA:TRUE" \
        -addext "keyUsage=critical,keyCertSign,cRLSign" -out "$1.pem" 2>/dev/null
}

leaf() { # name, CN, CA name, extendedKeyUsage, [subjectAltName]
    local name=$1 cn=$2 issuer=$3 eku=$4 san=${5:-}
    key "$name"
    openssl req -new -key "$name.key" -subj "/CN=$cn" -out "$name.csr" 2>/dev/null
    {
        echo "basicConstraints=critical,CA:FALSE"
        echo "keyUsage=critical,digitalSignature,keyEncipherment"
        echo "extendedKeyUsage=$eku"
        if [ -n "$san" ]; then echo "subjectAltName=$san"; fi
    } >"$name.ext"
    openssl x509 -req -in "$name.csr" -CA "$issuer.pem" -CAkey "$issuer.key" -CAcreateserial \
        -days "$days" -sha256 -extfile "$name.ext" -out "$name.pem" 2>/dev/null
    rm -f "$name.csr" "$name.ext"
}

ca ca wmr-test-ca
san="DNS:localhost,IP:127.0.0.1,IP:10.231.0.1,IP:10.231.0.2,IP:10.231.1.1"
for extra in "$@"; do san="$san,$extra"; done
leaf router router ca serverAuth,clientAuth "$san"
for role in controller base-r1 base-r2 planner dashboard intruder; do
    leaf "$role" "$role" ca clientAuth
done
ca rogue-ca wmr-rogue-ca
leaf rogue rogue rogue-ca clientAuth
rm -f ./*.srl
chmod 600 ./*.key
echo "certificates in $(pwd):" >&2
ls ./*.pem >&2
