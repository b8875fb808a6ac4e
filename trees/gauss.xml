<?xml version="1.0"?>
<!-- Gauss, the rover before AROA: follow the waypoints; at an obstacle stop and wait until it is gone. -->
<root BTCPP_format="4" main_tree_to_execute="Gauss">
  <Include file="path_following.xml"/>

  <BehaviorTree ID="Gauss">
    <Sequence name="Gauss" memory="false">
      <!-- Pinned on purpose, as the thesis's rover had it: no blind hold after the camera sees again,
           no hold timeout (a mission cannot set these for this tree). -->
      <SenseRover name="SenseRover" pose="{pose}" telemetry="{telemetry}" link="{link}" sent="{sent}"/>
      <SenseObstacles name="SenseObstacles" scan="{scan}" camera="{camera}" depth="{depth}"/>
      <JudgeSafety name="JudgeSafety" telemetry="{telemetry}" scan="{scan}" link="{link}" camera="{camera}"
                   sent="{sent}" blind_clear_time="0" hold_timeout="0" abort_reason="{abort_reason}" unsafe_reason="{unsafe_reason}"/>
      <Actuate name="Act" command="{command}">
        <Sequence name="Decide" memory="false">
          <MissionNotAborted name="NotAborted" abort_reason="{abort_reason}"/>
          <Selector name="Mission" memory="false">
            <SubTree ID="SafetyStop" name="Safety" unsafe_reason="{unsafe_reason}" command="{command}"/>
            <MissionComplete name="MissionComplete" route="{route}"/>
            <SuccessIsRunning name="WaitThenGoOn">
              <Sequence name="Blocked" memory="true">
                <ObstacleAhead name="ObstacleAhead" scan="{scan}" pose="{pose}" route="{route}" sent="{sent}"
                               telemetry="{telemetry}" obstacle_distance="{obstacle_distance}"
                               obstacle_offset="{obstacle_offset}"/>
                <StopForObstacle name="StopAtObstacle" obstacle_distance="{obstacle_distance}"
                                 obstacle_offset="{obstacle_offset}" command="{command}"/>
                <WaitUntilClear name="WaitUntilClear" scan="{scan}" pose="{pose}" route="{route}" command="{command}"/>
              </Sequence>
            </SuccessIsRunning>
            <SuccessIsRunning name="FollowThenGoOn">
              <SubTree ID="FollowPath" name="Follow" pose="{pose}" route="{route}" telemetry="{telemetry}"
                       sent="{sent}" command="{command}" abort_reason="{abort_reason}"/>
            </SuccessIsRunning>
          </Selector>
        </Sequence>
      </Actuate>
    </Sequence>
  </BehaviorTree>
</root>
