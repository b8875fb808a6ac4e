<?xml version="1.0"?>
<!-- Gauss, the rover before AROA: follow the waypoints; at an obstacle stop and wait until it is gone. -->
<root BTCPP_format="4" main_tree_to_execute="Gauss">
  <Include file="path_following.xml"/>

  <BehaviorTree ID="Gauss">
    <Sequence name="Gauss" memory="false">
      <SenseRover name="SenseRover" pose="{pose}" telemetry="{telemetry}"/>
      <SenseObstacles name="SenseObstacles" scan="{scan}"/>
      <MissionNotAborted name="NotAborted" abort_reason="{abort_reason}"/>
      <Selector name="Mission" memory="false">
        <SubTree ID="SafetyStop" name="Safety" telemetry="{telemetry}" scan="{scan}"
                 abort_reason="{abort_reason}" unsafe_reason="{unsafe_reason}"/>
        <MissionComplete name="MissionComplete" waypoints="{waypoints}"/>
        <SuccessIsRunning name="WaitThenGoOn">
          <Sequence name="Blocked" memory="true">
            <ObstacleAhead name="ObstacleAhead" scan="{scan}" pose="{pose}" waypoints="{waypoints}"
                           obstacle_distance="{obstacle_distance}"/>
            <StopRover name="StopAtObstacle"/>
            <WaitUntilClear name="WaitUntilClear" scan="{scan}" pose="{pose}" waypoints="{waypoints}"/>
          </Sequence>
        </SuccessIsRunning>
        <SuccessIsRunning name="FollowThenGoOn">
          <SubTree ID="FollowPath" name="Follow" pose="{pose}" waypoints="{waypoints}"
                   abort_reason="{abort_reason}"/>
        </SuccessIsRunning>
      </Selector>
    </Sequence>
  </BehaviorTree>
</root>
