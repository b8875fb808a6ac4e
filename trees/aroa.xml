<?xml version="1.0"?>
<!-- AROA: waypoint following with 3D obstacle avoidance (the thesis's logic, SPEC 4, 6, 7). -->
<root BTCPP_format="4" main_tree_to_execute="AROA">
  <Include file="path_following.xml"/>

  <BehaviorTree ID="AROA">
    <Sequence name="AROA" memory="false">
      <SenseRover name="SenseRover" pose="{pose}" telemetry="{telemetry}"/>
      <SenseObstacles name="SenseObstacles" scan="{scan}"/>
      <MissionNotAborted name="NotAborted" abort_reason="{abort_reason}"/>
      <Selector name="Mission" memory="false">
        <SubTree ID="SafetyStop" name="Safety" telemetry="{telemetry}" scan="{scan}"
                 abort_reason="{abort_reason}" unsafe_reason="{unsafe_reason}"/>
        <MissionComplete name="MissionComplete" waypoints="{waypoints}"/>
        <!-- A finished avoidance or waypoint is not the end of the mission: only MissionComplete is. -->
        <SuccessIsRunning name="AvoidThenGoOn">
          <SubTree ID="Avoidance" name="Avoid" scan="{scan}" pose="{pose}" waypoints="{waypoints}"
                   abort_reason="{abort_reason}"/>
        </SuccessIsRunning>
        <!-- An avoidance that gave up this tick must not let the path following move the rover. -->
        <Sequence name="Aborting" memory="false">
          <Inverter name="AbortRequested">
            <MissionNotAborted name="StillNotAborted" abort_reason="{abort_reason}"/>
          </Inverter>
          <HoldStop name="StopForAbort"/>
        </Sequence>
        <SuccessIsRunning name="FollowThenGoOn">
          <SubTree ID="FollowPath" name="Follow" pose="{pose}" waypoints="{waypoints}"
                   abort_reason="{abort_reason}"/>
        </SuccessIsRunning>
      </Selector>
    </Sequence>
  </BehaviorTree>

  <!-- SPEC 7: detect -> confirm static -> choose side -> scan-turn -> insert waypoint. -->
  <BehaviorTree ID="Avoidance">
    <Sequence name="Avoidance" memory="true">
      <ObstacleAhead name="ObstacleAhead" scan="{scan}" pose="{pose}" waypoints="{waypoints}"
                     obstacle_distance="{obstacle_distance}"/>
      <StopRover name="StopAtObstacle"/>
      <ConfirmStatic name="ConfirmStatic" scan="{scan}" pose="{pose}" waypoints="{waypoints}"
                     confirmed_distance="{confirmed_distance}"/>
      <ChooseSide name="ChooseSide" scan="{scan}" pose="{pose}" waypoints="{waypoints}" turn_side="{turn_side}"/>
      <ScanTurn name="ScanTurn" scan="{scan}" pose="{pose}" turn_side="{turn_side}"
                confirmed_distance="{confirmed_distance}" abort_reason="{abort_reason}"/>
      <InsertWaypoint name="InsertWaypoint" pose="{pose}" confirmed_distance="{confirmed_distance}"
                      waypoints="{waypoints}"/>
    </Sequence>
  </BehaviorTree>
</root>
