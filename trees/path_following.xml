<?xml version="1.0"?>
<!-- Subtrees shared by the AROA trees and the stop-only baseline (BehaviorTree.CPP format). -->
<root BTCPP_format="4">
  <!-- Unknown is not free: while the pose, the link or the camera cannot be trusted, hold STOP. -->
  <BehaviorTree ID="SafetyStop">
    <Sequence name="SafetyStop" memory="false">
      <Inverter name="Unsafe">
        <IsSafe name="IsSafe" unsafe_reason="{unsafe_reason}"/>
      </Inverter>
      <HoldStop name="HoldStop" command="{command}"/>
    </Sequence>
  </BehaviorTree>

  <!-- SPEC 4: turn towards the next waypoint, then drive to it; STOP and pop it on arrival. -->
  <BehaviorTree ID="FollowPath">
    <Sequence name="FollowPath" memory="false">
      <NextWaypoint name="NextWaypoint" route="{route}" goal="{goal}"/>
      <Selector name="ArriveOrSteer" memory="false">
        <Sequence name="Arrive" memory="true">
          <!-- waypoint_radius 0.10, pinned on purpose: the thesis's (the default tree's is 0.04) -->
          <WaypointReached name="WaypointReached" pose="{pose}" goal="{goal}" waypoint_radius="0.10"/>
          <StopRover name="StopAtWaypoint" command="{command}"/>
          <PopWaypoint name="PopWaypoint" route="{route}" route_out="{route}"/>
        </Sequence>
        <Sequence name="Steer" memory="false">
          <!-- memory: a turn once started runs until the rover reports it done; as the thesis's,
               it starts as soon as the rover reports STOP (turn_rest 0, pinned on purpose) -->
          <Selector name="Aligned" memory="true">
            <HeadingAligned name="HeadingAligned" pose="{pose}" goal="{goal}"/>
            <TurnToBearing name="TurnToBearing" pose="{pose}" telemetry="{telemetry}" sent="{sent}"
                           goal="{goal}" turn_rest="0" command="{command}" abort_reason="{abort_reason}"/>
          </Selector>
          <DriveForward name="DriveForward" command="{command}"/>
        </Sequence>
      </Selector>
    </Sequence>
  </BehaviorTree>
</root>
