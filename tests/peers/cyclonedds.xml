<?xml version="1.0" encoding="UTF-8"?>
<!-- Cyclone DDS on loopback only, for the Crazyswarm2 peer in runtime/tests/crazyswarm2_cyclone.rs.
     Without an explicit interface and unicast peer, Cyclone and RustDDS do not find each other
     inside a sandbox that has no multicast on loopback. -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain id="any">
    <General>
      <Interfaces>
        <NetworkInterface address="127.0.0.1"/>
      </Interfaces>
      <AllowMulticast>false</AllowMulticast>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>60</MaxAutoParticipantIndex>
      <Peers>
        <Peer address="127.0.0.1"/>
      </Peers>
    </Discovery>
  </Domain>
</CycloneDDS>
