<?xml version="1.0" encoding="UTF-8"?>
<!--
  Template: Cyclone DDS 0.10 configuration for an l2f run spread over several hosts (learner on
  one, actors and evaluator on others) without multicast. Either set two environment variables
  on each host (Cyclone expands ${NAME:-default} when it reads the file), or copy the file and
  edit the two marked places:
    1. NetworkInterface, L2F_DDS_INTERFACE: the interface name that reaches the other hosts,
       e.g. "eth0" (the default).
    2. Peers, L2F_DDS_PEER: the host to contact, by name or address (one; add Peer lines to a
       copy for more). Discovery is asymmetric: a participant that hears from one it
       did not list answers it, so listing the learner's host on every actor host is enough for
       learner and actors to meet. On the learner's host list the actor hosts too if you want the
       learner to find actors that started first (or just itself, 127.0.0.1).
  Start each process with CYCLONEDDS_URI=file:///path/to/this/copy.xml (deploy/start-*.sh
  take it by flag or environment). Every host must use the same domain id and the same
  MaxAutoParticipantIndex; open UDP ports 7400 + 250 * domain + 10 + 2 * index (and + 1) for
  index 0..MaxAutoParticipantIndex in the firewall.
  Traffic is unencrypted and unauthenticated unless DDS Security is added: on an untrusted
  network append a role's security.xml (deploy/security/README.md), e.g.
  CYCLONEDDS_URI=file:///path/multihost.xml,file:///path/credentials/actor/security.xml
  (deploy/start-*.sh --secure DIR append it). tests/deploy/multihost_partition_test.cpp runs
  this file between two network namespaces.
-->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <!-- 1. The interface towards the other hosts. -->
      <Interfaces>
        <NetworkInterface name="${L2F_DDS_INTERFACE:-eth0}"/>
      </Interfaces>
      <AllowMulticast>false</AllowMulticast>
      <!-- Cyclone's default size: on a real network large datagrams are split by IP, and losing
           one piece loses the whole datagram (loopback.xml raises it because loopback loses none). -->
      <MaxMessageSize>14720B</MaxMessageSize>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>32</MaxAutoParticipantIndex>
      <!-- 2. One Peer per host to contact, by name or address. -->
      <Peers>
        <Peer Address="${L2F_DDS_PEER:-learner-host.example}"/>
        <Peer Address="127.0.0.1"/>
      </Peers>
    </Discovery>
    <Internal>
      <!-- Samples larger than this are dropped on receipt (and not sent), with a warning in
           Cyclone's log: the largest l2f sample is a batch of idl::kMaxStepsPerBatch (16384)
           steps, about 7 MB with every final observation; a 46 MB batch from outside must not
           sit unacknowledged in the reader and stall its writer. Cyclone 0.10.2 tells the
           reader nothing; the learner counts such a batch as the gap in its actor's sequence
           (docs/reference/DDS-NOTES.md). -->
      <MaxSampleSize>16MB</MaxSampleSize>
      <Watermarks>
        <WhcHigh>4MB</WhcHigh>
      </Watermarks>
    </Internal>
  </Domain>
</CycloneDDS>
