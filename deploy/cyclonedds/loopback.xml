<?xml version="1.0" encoding="UTF-8"?>
<!--
  Cyclone DDS 0.10 configuration for every l2f process, script and test on one host (the
  default; l2f's participant factory sets CYCLONEDDS_URI to this file when it is unset, so no
  process ever runs with Cyclone's built-in default of the external interface plus multicast).
  Use: CYCLONEDDS_URI=file://<l2f checkout>/deploy/cyclonedds/loopback.xml (an absolute path; from
  the checkout's root, file://$PWD/deploy/cyclonedds/loopback.xml).
  Facts behind each setting: docs/reference/DDS-NOTES.md.
-->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <!-- Loopback only, unicast only: nothing leaves the host. -->
      <Interfaces>
        <NetworkInterface name="lo"/>
      </Interfaces>
      <AllowMulticast>false</AllowMulticast>
      <!-- Larger datagrams than the 14720 B default: a 55 kB policy snapshot or a batch of
           transitions goes in a few sends instead of dozens (loopback's MTU is 64 KiB). -->
      <MaxMessageSize>65500B</MaxMessageSize>
      <!-- Fragments as large as a datagram (default 1344 B): a 16 kB batch of 64 transitions is
           one fragment instead of 13 (the default 256-step batch of about 64 kB two instead of
           48), so fewer submessages to build, acknowledge and reassemble
           (one paper run of deploy/train.sh each, back to back: system time 0.45 -> 0.30 s
           in the actor and 2.69 -> 2.46 s in the learner; docs/reference/DDS-NOTES.md). -->
      <FragmentSize>62000B</FragmentSize>
    </General>
    <Discovery>
      <!-- With multicast off, processes find each other only through unicast ports derived from
           participant indices: "auto" picks a free one (0.10's default "none" never meets). -->
      <ParticipantIndex>auto</ParticipantIndex>
      <!-- 0.10 allows this many processes per host and domain (not one more); every discovery
           packet goes to each index's port, so keep it modest. -->
      <MaxAutoParticipantIndex>32</MaxAutoParticipantIndex>
      <Peers>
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
      <!-- A writer blocks when its unacknowledged data passes WhcHigh (default 500 kB): a few MB
           keep a fast actor streaming transitions while the learner acknowledges. -->
      <Watermarks>
        <WhcHigh>4MB</WhcHigh>
      </Watermarks>
      <!-- A reader that joins late (an actor, the evaluator) gets a writer's data once the
           writer's next heartbeat arrives: at the default base interval of 100 ms the actor
           of deploy/train.sh had the learner's run configuration 0.04-0.29 s after it started
           waiting, at 20 ms 8 ms after (paper config, two runs each); a 1M-step run's CPU time
           and the learner's update time did not change (two runs each). Discovery needs CPU
           too: 0.29 s in a later paper run, beside the learner clearing its replay pages. -->
      <HeartbeatInterval>20ms</HeartbeatInterval>
    </Internal>
  </Domain>
</CycloneDDS>
