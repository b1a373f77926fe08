<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS participant profile for an AIRGAIT graph on two hosts: the control PC
  (gait_reference, couple_controller, console) and the orthosis PC (hw_bridge, or
  sim_plant), on one lab network without relying on multicast.

  Every participant sends discovery to both hosts' unicast addresses (initial peers) and
  uses UDPv4 only: no shared-memory transport, so two participants on one machine talk
  over the network stack too, as across hosts.  Edit the two addresses to the hosts'
  own, copy the file to both hosts and point every process at it:

    export FASTDDS_DEFAULT_PROFILES_FILE=/path/to/fastdds_two_hosts.xml
    export ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET     # not LOCALHOST
    export ROS_DOMAIN_ID=<the lab's id>             # the same on both hosts

  Keep the hosts' clocks within 0.1 s of each other (chrony or PTP): the controller
  refuses samples stamped further ahead than that.  `airgait two-hosts` runs the graph
  on two network namespaces with exactly this file.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>airgait_udpv4</transport_id>
        <type>UDPv4</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="airgait_two_hosts" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>airgait_udpv4</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <initialPeersList>
            <!-- the control PC -->
            <locator><udpv4><address>192.168.77.10</address></udpv4></locator>
            <!-- the orthosis PC -->
            <locator><udpv4><address>192.168.77.20</address></udpv4></locator>
          </initialPeersList>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
