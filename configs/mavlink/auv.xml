<?xml version="1.0"?>
<mavlink>
  <!-- Project dialect of auv-autopilot / auv-sitl.
       Message id range: 52100 - 52199 (unallocated in pymavlink's all.xml; the tests check it), and the standard
       messages pymavlink 2.4.50 lacks, at their standard ids (the last ones below).
       Loaded at run time by drivers/mavlink_dialect.py: generated with mavgen into a per-user cache, never
       into site-packages. Routers and loggers that do not know this dialect still pass the messages on as
       UNKNOWN_<id>.

       Conventions for every message below:
       - time_usec is the time of validity of the sample on the sender's clock. In the simulator (lockstep or
         real time) that clock is the simulated time since the start of the run, in microseconds.
       - The local frame is NED (north, east, down, metres) about the navigation origin that the LBL network
         and the dock publish their positions in (the same origin for both).
       - Bearings and headings are measured from north, clockwise seen from above (towards east), in
         radians, wrapped to [-pi, pi].
       - These messages carry only what a real sensor would report. The simulator must never put truth
         (true position, true error, an "outlier" mark) in any field: fields named reserved are sent as 0
         and ignored on reception.
  -->
  <include>development.xml</include>
  <version>3</version>
  <dialect>0</dialect>
  <enums>
    <enum name="AUV_DVL_REFERENCE">
      <description>What a DVL velocity is measured against.</description>
      <entry value="0" name="AUV_DVL_REFERENCE_BOTTOM">
        <description>Bottom track: velocity of the vehicle over the ground.</description>
      </entry>
      <entry value="1" name="AUV_DVL_REFERENCE_WATER">
        <description>Water track: velocity of the vehicle through the water (relative to a water layer ahead of the transducer).</description>
      </entry>
    </enum>
  </enums>
  <messages>
    <message id="52100" name="AUV_LBL_RANGE">
      <description>One acoustic long-baseline (LBL) range: the reply of one seabed transponder to the vehicle's interrogation, as the vehicle's acoustic modem measured it. One message per reply received; an interrogation that gets no reply produces no message. The range is derived from the two-way travel time (time_usec - ping_time_usec, less the transponder's turn-around delay) and sound_speed_m_s.</description>
      <field type="uint64_t" name="time_usec" units="us">Reception time of the reply at the vehicle (simulated time in SITL).</field>
      <field type="uint64_t" name="ping_time_usec" units="us">Time at which the vehicle sent the interrogation that this reply answers (same clock as time_usec).</field>
      <field type="float" name="range_m" units="m">One-way slant range from the vehicle's transducer to the transponder, derived from the two-way travel time: range = sound_speed * (two-way travel time - turn-around delay) / 2.</field>
      <field type="float" name="sigma_m" units="m">Standard deviation (1 sigma) of range_m that the receiver should assume, as configured for the network. This is a nominal figure, not the actual error of this sample.</field>
      <field type="float" name="beacon_north" units="m">North coordinate of the transponder in the local NED frame, as published by the network (surveyed position).</field>
      <field type="float" name="beacon_east" units="m">East coordinate of the transponder in the local NED frame, as published by the network (surveyed position).</field>
      <field type="float" name="beacon_down" units="m">Down coordinate (depth) of the transponder in the local NED frame, as published by the network (surveyed position).</field>
      <field type="float" name="sound_speed_m_s" units="m/s">Sound speed used to convert the travel time into range_m.</field>
      <field type="uint8_t" name="beacon_id">Identifier of the transponder that replied (its reply channel), 0-255.</field>
      <field type="uint8_t" name="flags">Reserved: send 0, ignore on reception. (Never used to carry simulator truth such as an outlier mark.)</field>
    </message>
    <message id="52101" name="AUV_DVL">
      <description>Doppler velocity log (DVL) velocity in the body frame (x forward, y starboard, z down) at the DVL's time of validity.</description>
      <field type="uint64_t" name="time_usec" units="us">Time of validity of the measurement (simulated time in SITL).</field>
      <field type="float" name="vx" units="m/s">Velocity along body x (forward), relative to the reference given in reference.</field>
      <field type="float" name="vy" units="m/s">Velocity along body y (starboard), relative to the reference given in reference.</field>
      <field type="float" name="vz" units="m/s">Velocity along body z (down), relative to the reference given in reference.</field>
      <field type="float" name="sigma" units="m/s">Standard deviation (1 sigma) of each velocity component (the DVL's figure of merit). NaN if unknown.</field>
      <field type="float" name="altitude" units="m" invalid="NaN">Height of the transducer above the bottom, from the beams' ranges. NaN if no bottom lock.</field>
      <field type="uint8_t" name="reference" enum="AUV_DVL_REFERENCE">What the velocity is measured against: bottom (over ground) or water (through water).</field>
      <field type="uint8_t" name="valid">1: the velocity is valid. 0: no lock; vx, vy, vz and sigma are to be ignored.</field>
    </message>
    <message id="52102" name="AUV_DOCK_BEACONS">
      <description>The docking station's acoustic report of its own pose and of its beacons (the vector-field nodes, rigidly attached to the dock), broadcast at a low rate (about 0.1-1 Hz) and received some latency after the dock measured it. Positions are computed by the dock from its own (noisy) position fix and compass heading. Dock frame: origin at the entrance on the dock axis, x along the axis (the direction a vehicle heads when it enters), y to starboard, z down. Array entries at index count and above are unused (sent as 0).</description>
      <field type="uint64_t" name="time_usec" units="us">Time at which the dock measured the pose reported here (time of validity; the message arrives later by the acoustic latency). Simulated time in SITL.</field>
      <field type="float[4]" name="beacon_north" units="m">North coordinates of the beacons in the local NED frame, as the dock publishes them.</field>
      <field type="float[4]" name="beacon_east" units="m">East coordinates of the beacons in the local NED frame, as the dock publishes them.</field>
      <field type="float[4]" name="beacon_down" units="m">Down coordinates (depths) of the beacons in the local NED frame, as the dock publishes them.</field>
      <field type="float" name="dock_north" units="m">North coordinate of the dock's origin (the entrance, on the axis) in the local NED frame, from the dock's own position fix.</field>
      <field type="float" name="dock_east" units="m">East coordinate of the dock's origin (the entrance, on the axis) in the local NED frame, from the dock's own position fix.</field>
      <field type="float" name="dock_down" units="m">Down coordinate (depth) of the dock's origin in the local NED frame.</field>
      <field type="float" name="dock_heading_rad" units="rad">Heading of the dock's entry axis as measured by the dock's own compass: the direction a vehicle travels when it enters the dock (from the mouth towards the inside), from north, clockwise, [-pi, pi].</field>
      <field type="float" name="position_sigma_m" units="m">Standard deviation (1 sigma, per horizontal axis) of the dock's position fix (nominal).</field>
      <field type="float" name="heading_sigma_rad" units="rad">Standard deviation (1 sigma) of dock_heading_rad (nominal).</field>
      <field type="uint8_t[4]" name="beacon_id">Identifiers of the beacons, in the order of the node list (the order in which guidance weights are given).</field>
      <field type="uint8_t" name="count">Number of valid beacon entries, 0-4.</field>
      <field type="uint8_t" name="docking_beacon_id">Identifier (one of beacon_id) of the beacon that marks the docking node.</field>
      <field type="uint8_t" name="dock_id">Identifier of the docking station.</field>
    </message>
    <message id="52103" name="AUV_DOCK_USBL">
      <description>Terminal-homing fix: the vehicle as seen by the dock's ultra-short-baseline (USBL) head at the dock's origin (the entrance), relayed to the vehicle. Sent only while the vehicle is within the USBL's range; a lost fix produces no message. Vector from the dock's origin to the vehicle in NED: north = r cos(el) cos(brg), east = r cos(el) sin(brg), down = -r sin(el).</description>
      <field type="uint64_t" name="time_usec" units="us">Time of validity of the fix (simulated time in SITL).</field>
      <field type="float" name="range_m" units="m">Slant range from the dock's origin to the vehicle.</field>
      <field type="float" name="bearing_rad" units="rad">Bearing of the vehicle as seen from the dock's origin, in the NED frame: from north, clockwise (towards east), [-pi, pi]. Not relative to the dock's axis. The bearing of the dock from the vehicle is bearing_rad + pi.</field>
      <field type="float" name="elevation_rad" units="rad">Elevation of the vehicle above the horizontal plane through the dock's origin: positive when the vehicle is above (shallower than) the dock, [-pi/2, pi/2].</field>
      <field type="float" name="sigma_range_m" units="m">Standard deviation (1 sigma) of range_m (nominal).</field>
      <field type="float" name="sigma_bearing_rad" units="rad">Standard deviation (1 sigma) of bearing_rad (nominal).</field>
      <field type="float" name="sigma_elevation_rad" units="rad">Standard deviation (1 sigma) of elevation_rad (nominal).</field>
      <field type="uint8_t" name="dock_id">Identifier of the docking station that made the fix.</field>
      <field type="uint8_t" name="valid">1: the fix is valid. 0: no fix (the other fields are to be ignored).</field>
      <extensions/>
      <field type="float" name="dock_heading_rad" units="rad">The dock's axis heading (its compass, which makes the bearing absolute) at time_usec, from north, clockwise, [-pi, pi].</field>
      <field type="float" name="sigma_dock_heading_rad" units="rad">Standard deviation (1 sigma) of dock_heading_rad; 0: no heading in this fix (a sender without the extension).</field>
    </message>
    <message id="52104" name="AUV_SIM_STATUS">
      <description>Status of the simulator (auv-sitl), sent to the autopilot at about 1 Hz so that a ground station can show it. Not a sensor: the autopilot must not use it for navigation or control.</description>
      <field type="uint64_t" name="time_usec" units="us">Simulated time since the start of the run.</field>
      <field type="uint32_t" name="step">Number of simulation steps integrated so far.</field>
      <field type="uint32_t" name="late_commands">Number of steps at which the autopilot's actuator command arrived after its deadline (real-time mode) or after the lockstep timeout (lockstep mode).</field>
      <field type="uint32_t" name="missed_commands">Number of steps integrated with the previous actuator command because no new command arrived at all.</field>
      <field type="float" name="real_time_factor">Simulated time over wall-clock time over the last report interval (1.0 in real-time mode when keeping up).</field>
      <field type="uint8_t" name="lockstep">1: lockstep (the simulator waits for the autopilot's command each step). 0: real time on the wall clock.</field>
    </message>
    <message id="52105" name="AUV_POSITION_FIX">
      <description>An absolute horizontal position of the vehicle from outside the acoustic network, with its uncertainty: a satellite fix taken at the surface before diving (carried down by dead reckoning to the time of validity), or the position a previous mission leg handed over. A navigator may initialise from it; the LBL network refines it.</description>
      <field type="uint64_t" name="time_usec" units="us">Time of validity of the position (simulated time in SITL).</field>
      <field type="float" name="north" units="m">North coordinate in the local NED frame.</field>
      <field type="float" name="east" units="m">East coordinate in the local NED frame.</field>
      <field type="float" name="sigma_m" units="m">Standard deviation (1 sigma) of each horizontal coordinate.</field>
      <field type="uint8_t" name="source">0: surface satellite fix carried down; 1: another navigator's estimate. Informative only.</field>
    </message>
    <!-- A standard message newer than pymavlink 2.4.50's dialects (common.xml has it since 2022; the pin is in
         pyproject.toml), defined here with its standard id, fields and so CRC extra (182, checked by the tests),
         so that the vehicle can announce its metadata the standard way. Remove it when the pymavlink pin moves
         to a version whose common.xml has it: mavgen refuses a message defined twice. -->
    <message id="397" name="COMPONENT_METADATA">
      <description>Component metadata message, which may be requested using MAV_CMD_REQUEST_MESSAGE: the MAVLink FTP URI and CRC32 of the component's general metadata file (COMP_METADATA_TYPE_GENERAL), which lists the other metadata files (parameters) and where they are.</description>
      <field type="uint32_t" name="time_boot_ms" units="ms">Timestamp (time since system boot).</field>
      <field type="uint32_t" name="file_crc">CRC32 of the general metadata file.</field>
      <field type="char[100]" name="uri">MAVLink FTP URI for the general metadata file (COMP_METADATA_TYPE_GENERAL), which may be compressed with xz. Zero terminated.</field>
    </message>
  </messages>
</mavlink>
