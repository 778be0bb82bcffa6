<?xml version="1.0" encoding="UTF-8"?>
<!--
  Template: Cyclone DDS 0.10 configuration for an l2f run spread over several hosts (learner on
  one, actors and evaluator on others) without multicast. Copy it, then edit the two marked
  places on each host:
    1. NetworkInterface: the interface (or address) that reaches the other hosts, e.g. "eth0".
    2. Peers: the hosts to contact. Discovery is asymmetric: a participant that hears from one it
       did not list answers it, so listing the learner's host on every actor host is enough for
       learner and actors to meet. On the learner's host list the actor hosts too if you want the
       learner to find actors that started first (or just itself, 127.0.0.1).
  Start each process with CYCLONEDDS_URI=file:///path/to/this/copy.xml (deploy/start-*.sh
  take it by flag or environment). Every host must use the same domain id and the same
  MaxAutoParticipantIndex; open UDP ports 7400 + 250 * domain + 10 + 2 * index (and + 1) for
  index 0..MaxAutoParticipantIndex in the firewall.
  Traffic is unencrypted and unauthenticated: use it on a trusted network only (DDS Security is
  a later step).
-->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <!-- 1. The interface towards the other hosts. -->
      <Interfaces>
        <NetworkInterface name="eth0"/>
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
        <Peer Address="learner-host.example"/>
        <Peer Address="127.0.0.1"/>
      </Peers>
    </Discovery>
    <Internal>
      <Watermarks>
        <WhcHigh>4MB</WhcHigh>
      </Watermarks>
    </Internal>
  </Domain>
</CycloneDDS>
