#!/usr/bin/env bash
# Makes the DDS Security credentials of one l2f deployment with openssl: an identity CA, a
# permissions CA, one identity certificate per role, the signed governance document, one signed
# permissions document per role, and per role a Cyclone DDS configuration fragment holding only
# the <Security> section (deploy/security/README.md explains every choice and the Cyclone 0.10.2
# constraints behind them).
#   deploy/security/make-credentials.sh --out DIR [--roles "learner actor evaluator monitor follower"]
#       [--organization NAME] [--days N] [--domains MIN-MAX] [--protection encrypt|sign]
# DIR/<role>/security.xml is appended to the network configuration, never a replacement for it:
#   CYCLONEDDS_URI="file://$PWD/deploy/cyclonedds/loopback.xml,file://DIR/learner/security.xml"
# (deploy/start-*.sh --secure DIR do exactly that). Keys are written mode 0600; DIR/ca/*.key
# are the deployment's root of trust: keep them off the hosts that run processes.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/../common.sh"
out="" roles="learner actor evaluator monitor follower" organization="l2f" days=365 domains="0-230"
protection="encrypt"
while [[ $# -gt 0 ]]; do
  case "$1" in
    --out) out="$2"; shift 2 ;;
    --roles) roles="$2"; shift 2 ;;
    --organization) organization="$2"; shift 2 ;;
    --days) days="$2"; shift 2 ;;
    --domains) domains="$2"; shift 2 ;;
    --protection) protection="$2"; shift 2 ;;
    -h|--help) l2f_help; exit 0 ;;
    --version) l2f_version; exit 0 ;;
    *) l2f_usage_error "unknown argument '$1'" ;;
  esac
done
die() { l2f_usage_error "$@"; }
[[ -n "$out" ]] || die "--out is required"
command -v openssl >/dev/null || l2f_die "openssl is not installed (Debian: apt-get install openssl)"
[[ "$days" =~ ^[0-9]+$ && "$days" -ge 1 ]] || die "--days must be a positive integer, got '$days'"
[[ "$domains" =~ ^([0-9]+)-([0-9]+)$ ]] || die "--domains must be MIN-MAX, got '$domains'"
domain_min="${BASH_REMATCH[1]}" domain_max="${BASH_REMATCH[2]}"
# Cyclone 0.10.2's access-control parser refuses domain ids above 230 in these documents.
(( domain_min <= domain_max && domain_max <= 230 )) || die "--domains must lie within 0-230, got '$domains'"
case "$protection" in
  encrypt) kind=ENCRYPT ;;
  sign) kind=SIGN ;;
  *) die "--protection must be encrypt or sign, got '$protection'" ;;
esac
# The subject's attributes go into the permissions documents verbatim: no commas, slashes or
# equals signs that would change how Cyclone splits them.
[[ "$organization" =~ ^[A-Za-z0-9._-]+$ ]] || die "--organization must be letters, digits, '.', '_' or '-', got '$organization'"

# What each role may publish and subscribe to (topic names: idl/include/l2f/idl/topics.hpp;
# publishers and subscribers: the comment at the top of each idl/*.idl).
policy="rt/l2f/policy" behaviour_policy="l2f/behaviour_policy" run_config="l2f/run_config"
transitions="l2f/transitions"
status="l2f/status" metrics="l2f/metrics"
publishes() {
  case "$1" in
    learner) echo "$policy $behaviour_policy $run_config $status $metrics" ;;
    actor) echo "$transitions $status $metrics" ;;
    evaluator|monitor|follower) echo "$status $metrics" ;;
    *) die "unknown role '$1' (learner, actor, evaluator, monitor, follower)" ;;
  esac
}
subscribes() {
  case "$1" in
    learner) echo "$transitions $status" ;;
    # The actors fly the behaviour policy (TD3's online actor), the evaluator the deployed one.
    actor) echo "$behaviour_policy $run_config $status" ;;
    evaluator) echo "$policy $run_config $status" ;;
    # A flight stack (l2f-policy-follower, follower/src/dds_follower.cpp) reads the policy and
    # nothing else: it flies what passes its own gates, takes no environment from the run
    # configuration and watches no other process. Its heartbeat and its rejections by reason
    # (metrics) go out so that l2f-monitor lists it.
    follower) echo "$policy" ;;
    monitor) echo "$status $metrics $policy $run_config" ;;
  esac
}
for role in $roles; do publishes "$role" >/dev/null; done

mkdir -p "$out/ca"
out="$(cd "$out" && pwd)"
umask 077
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

# Identity certificates and both CAs: EC prime256v1 (Cyclone 0.10.2 accepts only that and RSA
# 2048; other keys fail authentication with "Certificate authentication algorithm unknown").
new_key() { openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:prime256v1 -out "$1" 2>/dev/null; }
new_ca() {  # new_ca NAME COMMON_NAME
  new_key "$out/ca/$1.key"
  openssl req -x509 -new -key "$out/ca/$1.key" -sha256 -days "$days" -subj "/O=$organization/CN=$2" \
    -out "$out/ca/$1.pem"
}
[[ -f "$out/ca/identity_ca.pem" ]] || new_ca identity_ca "$organization identity CA"
[[ -f "$out/ca/permissions_ca.pem" ]] || new_ca permissions_ca "$organization permissions CA"
# S/MIME with -text: Cyclone verifies only this form (without -text, or with -binary, -nocerts
# or -outform, verification fails with code 127).
sign() { openssl smime -sign -text -in "$1" -out "$2" -signer "$out/ca/permissions_ca.pem" -inkey "$out/ca/permissions_ca.key"; }

domains_xml="<domains><id_range><min>$domain_min</min><max>$domain_max</max></id_range></domains>"
cat > "$out/governance.xml" <<XML
<?xml version="1.0" encoding="UTF-8"?>
<!-- l2f governance: only authenticated participants join, every topic is access-controlled,
     and discovery, liveliness and data are protected ($kind). -->
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      $domains_xml
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>$kind</discovery_protection_kind>
      <liveliness_protection_kind>$kind</liveliness_protection_kind>
      <rtps_protection_kind>NONE</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>$kind</metadata_protection_kind>
          <data_protection_kind>$kind</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
XML
sign "$out/governance.xml" "$out/governance.p7s"

# Validity needs date and time: a date alone in not_after counts as expired.
not_before="$(date -u -d '-1 day' +%Y-%m-%dT%H:%M:%S)"
not_after="$(date -u -d "+$days days" +%Y-%m-%dT%H:%M:%S)"
topics_xml() { local t; for t in "$@"; do printf '<topic>%s</topic>' "$t"; done; }
for role in $roles; do
  dir="$out/$role"
  mkdir -p "$dir"
  new_key "$dir/identity.key"
  openssl req -new -key "$dir/identity.key" -subj "/O=$organization/CN=$role" -out "$work/$role.csr"
  openssl x509 -req -in "$work/$role.csr" -CA "$out/ca/identity_ca.pem" -CAkey "$out/ca/identity_ca.key" \
    -CAcreateserial -CAserial "$work/serial" -sha256 -days "$days" -out "$dir/identity.pem" 2>/dev/null
  # subject_name: upper-case keys, no space after a comma, every attribute of the certificate.
  cat > "$dir/permissions.xml" <<XML
<?xml version="1.0" encoding="UTF-8"?>
<!-- l2f permissions of the $role role. Everything not granted is denied. -->
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="l2f_$role">
      <subject_name>CN=$role,O=$organization</subject_name>
      <validity><not_before>$not_before</not_before><not_after>$not_after</not_after></validity>
      <allow_rule>
        $domains_xml
        <publish><topics>$(topics_xml $(publishes "$role"))</topics></publish>
        <subscribe><topics>$(topics_xml $(subscribes "$role"))</topics></subscribe>
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
XML
  sign "$dir/permissions.xml" "$dir/permissions.p7s"
  cp "$out/ca/identity_ca.pem" "$out/ca/permissions_ca.pem" "$out/governance.p7s" "$dir/"
  # The plugins load by short name: Debian's libddsc finds them in its own folder
  # (/usr/lib/x86_64-linux-gnu/libddsc0debian/); a full path would have to end in .so.
  cat > "$dir/security.xml" <<XML
<?xml version="1.0" encoding="UTF-8"?>
<!-- DDS Security of the l2f $role role, made by deploy/security/make-credentials.sh. Only the
     <Security> section: list it after the network configuration in CYCLONEDDS_URI, e.g.
     CYCLONEDDS_URI=file:///path/to/deploy/cyclonedds/loopback.xml,file://$dir/security.xml
     Every file it names is in this folder, so the folder can be copied to the role's host
     (then fix the paths, or make the credentials there with the same --out path). -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <Security>
      <Authentication>
        <Library path="dds_security_auth" initFunction="init_authentication" finalizeFunction="finalize_authentication"/>
        <IdentityCA>file:$dir/identity_ca.pem</IdentityCA>
        <IdentityCertificate>file:$dir/identity.pem</IdentityCertificate>
        <PrivateKey>file:$dir/identity.key</PrivateKey>
      </Authentication>
      <AccessControl>
        <Library path="dds_security_ac" initFunction="init_access_control" finalizeFunction="finalize_access_control"/>
        <PermissionsCA>file:$dir/permissions_ca.pem</PermissionsCA>
        <Governance>file:$dir/governance.p7s</Governance>
        <Permissions>file:$dir/permissions.p7s</Permissions>
      </AccessControl>
      <Cryptographic>
        <Library path="dds_security_crypto" initFunction="init_crypto" finalizeFunction="finalize_crypto"/>
      </Cryptographic>
    </Security>
  </Domain>
</CycloneDDS>
XML
done
echo "credentials for roles: $roles in $out (domains $domains, protection $kind, valid $days days)"
