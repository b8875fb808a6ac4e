<?xml version="1.0"?>
<!-- The thesis's logic (SPEC 4, 6, 7), kept as it was built so chapter 7 can be reproduced:
     single-frame detection, a 2 s confirm, side by weights, 10 deg scan steps, a waypoint at
     twice the confirmed distance. -->
<root BTCPP_format="4" main_tree_to_execute="Thesis">
  <Include file="path_following.xml"/>

  <BehaviorTree ID="Thesis">
    <Sequence name="Thesis" memory="false">
      <!-- Sense: one snapshot of the rover and the camera, judged, at the top of the tick. Pinned on
           purpose, as the thesis had it: the rover moves as soon as the camera sees again, and a hold
           lasts until it clears (a mission cannot set these for this tree). -->
      <SenseRover name="SenseRover" pose="{odom}" telemetry="{telemetry}" link="{link}" sent="{sent}"/>
      <SenseObstacles name="SenseObstacles" scan="{scan}" camera="{camera}" depth="{depth}"/>
      <!-- Beyond the thesis: the odometry corrected against a map of what the camera saw (the
           decisions below do not read the map; they get a pose that does not drift). -->
      <Localise name="Localise" odom="{odom}" scan="{scan}" local_map="{local_map}" telemetry="{telemetry}"
                pose_estimate="{pose_estimate}" pose="{pose}" scan_pose="{scan_pose}" loc_state="{localisation}"/>
      <UpdateMap name="UpdateMap" pose="{pose}" scan_pose="{scan_pose}" scan="{scan}" telemetry="{telemetry}"
                 local_map="{local_map}"/>
      <JudgeSafety name="JudgeSafety" telemetry="{telemetry}" scan="{scan}" link="{link}" camera="{camera}"
                   sent="{sent}" loc_state="{localisation}" blind_clear_time="0" hold_timeout="0"
                   abort_reason="{abort_reason}" unsafe_reason="{unsafe_reason}"/>
      <!-- Decide, then act: Actuate sends what the decision asked for (STOP when nothing did). -->
      <Actuate name="Act" command="{command}" loc_state="{localisation}">
        <Sequence name="Decide" memory="false">
          <MissionNotAborted name="NotAborted" abort_reason="{abort_reason}"/>
          <Selector name="Mission" memory="false">
            <SubTree ID="SafetyStop" name="Safety" unsafe_reason="{unsafe_reason}" command="{command}"/>
            <MissionComplete name="MissionComplete" route="{route}"/>
            <!-- A finished avoidance or waypoint is not the end of the mission: only MissionComplete is. -->
            <SuccessIsRunning name="AvoidThenGoOn">
              <SubTree ID="Avoidance" name="Avoid" scan="{scan}" pose="{pose}" route="{route}" sent="{sent}"
                       telemetry="{telemetry}" command="{command}" abort_reason="{abort_reason}"/>
            </SuccessIsRunning>
            <!-- An avoidance that gave up this tick must not let the path following move the rover. -->
            <Sequence name="Aborting" memory="false">
              <Inverter name="AbortRequested">
                <MissionNotAborted name="StillNotAborted" abort_reason="{abort_reason}"/>
              </Inverter>
              <HoldStop name="StopForAbort" command="{command}"/>
            </Sequence>
            <SuccessIsRunning name="FollowThenGoOn">
              <SubTree ID="FollowPath" name="Follow" pose="{pose}" route="{route}" telemetry="{telemetry}"
                       sent="{sent}" command="{command}" abort_reason="{abort_reason}"/>
            </SuccessIsRunning>
          </Selector>
        </Sequence>
      </Actuate>
    </Sequence>
  </BehaviorTree>

  <!-- SPEC 7: detect -> confirm static -> choose side -> scan-turn -> insert waypoint. -->
  <BehaviorTree ID="Avoidance">
    <Sequence name="Avoidance" memory="true">
      <ObstacleAhead name="ObstacleAhead" scan="{scan}" pose="{pose}" route="{route}" sent="{sent}"
                     telemetry="{telemetry}" obstacle_distance="{obstacle_distance}"
                     obstacle_offset="{obstacle_offset}"/>
      <StopForObstacle name="StopAtObstacle" obstacle_distance="{obstacle_distance}"
                       obstacle_offset="{obstacle_offset}" command="{command}"/>
      <ConfirmStatic name="ConfirmStatic" scan="{scan}" pose="{pose}" route="{route}" command="{command}"
                     confirmed_distance="{confirmed_distance}"/>
      <ChooseSide name="ChooseSide" scan="{scan}" pose="{pose}" route="{route}" turn_side="{turn_side}"/>
      <!-- turn_rest 0, pinned on purpose: the thesis turned as soon as the rover reported STOP. -->
      <ScanTurn name="ScanTurn" scan="{scan}" pose="{pose}" telemetry="{telemetry}" sent="{sent}"
                turn_side="{turn_side}" confirmed_distance="{confirmed_distance}" turn_rest="0"
                command="{command}" abort_reason="{abort_reason}"/>
      <InsertWaypoint name="InsertWaypoint" pose="{pose}" confirmed_distance="{confirmed_distance}"
                      route="{route}" route_out="{route}"/>
    </Sequence>
  </BehaviorTree>
</root>
