#!/usr/bin/env bash
# Make the DDS Security material of the "net-secure" profile (openssl only):
#   scripts/make-security.sh DIR [IDENTITY...]
# DIR/ca.pem                 identity CA and permissions CA (one self-signed EC P-256 CA)
# DIR/private/ca.key         its key: keep it off the bench hosts once the files are made
# DIR/governance.p7s         deploy/security/governance.xml signed by the CA (S/MIME, clear text)
# DIR/ID/identity.pem|.key   one certificate (subject CN=ID,O=epsil) and key per identity
# DIR/ID/permissions.p7s     deploy/security/permissions/ID.xml filled in and signed by the CA
# IDENTITY defaults to every template in deploy/security/permissions/. An existing CA in DIR is
# reused (re-running adds or renews identities without invalidating the others).
# Environment: EPSIL_SECURITY_ORG (default epsil), EPSIL_SECURITY_DAYS (default 3650).
# Services then run with EPSIL_SECURITY_DIR=DIR EPSIL_SECURITY_IDENTITY=ID --profile net-secure.
set -euo pipefail
if [ $# -lt 1 ] || [ "$1" = "-h" ] || [ "$1" = "--help" ]; then
  sed -n '2,14p' "$0" | sed 's/^# \{0,1\}//'
  [ $# -ge 1 ] && exit 0 || exit 2
fi
command -v openssl >/dev/null || { echo "make-security.sh: openssl not found" >&2; exit 1; }
src="$(cd "$(dirname "$0")/.." && pwd)/deploy/security"
dir=$1; shift
org=${EPSIL_SECURITY_ORG:-epsil}
days=${EPSIL_SECURITY_DAYS:-3650}
[ -f "$src/governance.xml" ] || { echo "make-security.sh: $src/governance.xml missing" >&2; exit 1; }
if [ $# -eq 0 ]; then
  set -- $(cd "$src/permissions" && ls *.xml | sed 's/\.xml$//')
fi
mkdir -p "$dir/private"
chmod 700 "$dir/private"
umask 077
q() { "$@" >/dev/null 2>"$dir/private/openssl.log" || { cat "$dir/private/openssl.log" >&2; echo "make-security.sh: failed: $*" >&2; exit 1; }; }

if [ ! -f "$dir/ca.pem" ] || [ ! -f "$dir/private/ca.key" ]; then
  q openssl ecparam -name prime256v1 -genkey -noout -out "$dir/private/ca.key"
  q openssl req -x509 -new -sha256 -key "$dir/private/ca.key" -days "$days" \
    -subj "/O=$org/CN=$org DDS CA" \
    -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign,digitalSignature" \
    -out "$dir/ca.pem"
  echo "make-security.sh: new CA $dir/ca.pem"
fi
umask 022
chmod 644 "$dir/ca.pem"
cp "$src/governance.xml" "$dir/governance.xml"
q openssl smime -sign -text -in "$dir/governance.xml" -out "$dir/governance.p7s" \
  -signer "$dir/ca.pem" -inkey "$dir/private/ca.key"

not_before=$(date -u -d '-1 day' +%Y-%m-%dT%H:%M:%SZ)
not_after=$(date -u -d "+$days days" +%Y-%m-%dT%H:%M:%SZ)
ext="$dir/private/leaf.ext"
printf 'basicConstraints=critical,CA:FALSE\nkeyUsage=critical,digitalSignature,keyAgreement\n' > "$ext"
for id in "$@"; do
  tpl="$src/permissions/$id.xml"
  [ -f "$tpl" ] || { echo "make-security.sh: no permissions template $tpl" >&2; exit 1; }
  d="$dir/$id"
  mkdir -p "$d"
  umask 077
  q openssl ecparam -name prime256v1 -genkey -noout -out "$d/identity.key"
  umask 022
  q openssl req -new -sha256 -key "$d/identity.key" -subj "/O=$org/CN=$id" -out "$d/identity.csr"
  q openssl x509 -req -sha256 -in "$d/identity.csr" -CA "$dir/ca.pem" -CAkey "$dir/private/ca.key" \
    -set_serial "0x$(openssl rand -hex 8)" -days "$days" -extfile "$ext" -out "$d/identity.pem"
  rm -f "$d/identity.csr"
  # subject as the DDS Security spec writes it (RFC 4514 order, most specific first)
  sed -e "s|@SUBJECT@|CN=$id,O=$org|" -e "s|@NOT_BEFORE@|$not_before|" -e "s|@NOT_AFTER@|$not_after|" \
    "$tpl" > "$d/permissions.xml"
  q openssl smime -sign -text -in "$d/permissions.xml" -out "$d/permissions.p7s" \
    -signer "$dir/ca.pem" -inkey "$dir/private/ca.key"
  q openssl verify -CAfile "$dir/ca.pem" "$d/identity.pem"
done
rm -f "$dir/private/openssl.log"
echo "make-security.sh: $dir: governance.p7s and identities: $*"
