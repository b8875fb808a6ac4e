<?xml version="1.0"?>
<!-- AROA: waypoint following with obstacle avoidance on a local obstacle map. The thesis's card
     (detect -> confirm static -> choose side -> scan-turn -> insert waypoint) with each step
     seeing the whole view and remembering it: trees/thesis.xml keeps the thesis's own logic. -->
<root BTCPP_format="4" main_tree_to_execute="AROA">
  <Include file="path_following.xml"/>

  <BehaviorTree ID="AROA">
    <Sequence name="AROA" memory="false">
      <!-- Sense: one snapshot of the rover, the camera and the map, judged, at the top of the tick. -->
      <SenseRover name="SenseRover" pose="{odom}" telemetry="{telemetry}" link="{link}" sent="{sent}"
                  winding="{winding}"/>
      <SenseObstacles name="SenseObstacles" scan="{scan}" camera="{camera}" depth="{depth}"/>
      <!-- The odometry corrected against the map as the last tick left it; then the scan goes into
           the map at the corrected pose: one map to navigate on and to localise against. -->
      <Localise name="Localise" odom="{odom}" scan="{scan}" local_map="{local_map}" telemetry="{telemetry}"
                pose_estimate="{pose_estimate}" pose="{pose}" scan_pose="{scan_pose}" loc_state="{localisation}"/>
      <RecordTrack name="RecordTrack" pose="{pose}" track="{track}"/>
      <UpdateMap name="UpdateMap" pose="{pose}" scan_pose="{scan_pose}" scan="{scan}" telemetry="{telemetry}"
                 local_map="{local_map}"/>
      <!-- Critical ends the mission (STOP); low sends the rover home. -->
      <JudgeBattery name="JudgeBattery" telemetry="{telemetry}" battery="{battery}" abort_reason="{abort_reason}"/>
      <!-- A blind camera does not hold the rover here: it only keeps it from driving forward,
           so an avoidance under way goes on (ForwardClear, BackUp). -->
      <JudgeSafety name="JudgeSafety" telemetry="{telemetry}" scan="{scan}" link="{link}" camera="{camera}"
                   sent="{sent}" loc_state="{localisation}" blind_stops="false" abort_reason="{abort_reason}"
                   unsafe_reason="{unsafe_reason}" blind="{blind}"/>
      <!-- Decide, then act: Actuate sends what the decision asked for (STOP when nothing did). -->
      <Actuate name="Act" command="{command}" loc_state="{localisation}">
        <Sequence name="Decide" memory="false">
          <!-- A low battery, or a mission given up with on_failure: home, turns the route for home. -->
          <GoHome name="GoHome" route="{route}" pose="{pose}" track="{track}" battery="{battery}"
                  abort_reason="{abort_reason}" unsafe_reason="{unsafe_reason}" route_out="{route}"
                  abort_reason_out="{abort_reason}" homing="{homing}" asked="{go_home}"/>
          <MissionNotAborted name="NotAborted" abort_reason="{abort_reason}"/>
          <Selector name="Mission" memory="false">
            <SubTree ID="SafetyStop" name="Safety" unsafe_reason="{unsafe_reason}" command="{command}"/>
            <Sequence name="Pause" memory="false">
              <Paused name="Paused" paused="{paused}"/>
              <HoldStop name="HoldWhilePaused" command="{command}"/>
            </Sequence>
            <!-- In a keepout zone (it started there): out by the shortest way first. -->
            <SuccessIsRunning name="LeaveThenGoOn">
              <LeaveKeepout name="LeaveKeepout" pose="{pose}" route="{route}" route_out="{route}"/>
            </SuccessIsRunning>
            <MissionComplete name="MissionComplete" route="{route}"/>
            <!-- With a map loaded: a leg blocked on the whole map (a wall between rooms) is planned
                 over all of it, through doors, before the local avoidance sees it; its corners go
                 before the waypoint, and what is new on the way is the avoidance's. -->
            <SuccessIsRunning name="RouteThenGoOn">
              <RouteOnMap name="RouteOnMap" local_map="{local_map}" pose="{pose}" route="{route}" no_way="{no_way}"
                          route_out="{route}" command="{command}" no_way_out="{no_way}" abort_reason="{abort_reason}"/>
            </SuccessIsRunning>
            <SuccessIsRunning name="AvoidThenGoOn">
              <SubTree ID="Avoidance" name="Avoid" local_map="{local_map}" scan="{scan}" pose="{pose}"
                       route="{route}" sent="{sent}" telemetry="{telemetry}" command="{command}"
                       no_way="{no_way}" abort_reason="{abort_reason}"/>
            </SuccessIsRunning>
            <SuccessIsRunning name="SkipThenGoOn">
              <SkipUnreachable name="SkipUnreachable" local_map="{local_map}" pose="{pose}" route="{route}" route_out="{route}"
                               no_way="{no_way}" abort_reason="{abort_reason}"/>
            </SuccessIsRunning>
            <!-- Something that gave up this tick must not let the path following move the rover. -->
            <Sequence name="Aborting" memory="false">
              <Inverter name="AbortRequested">
                <MissionNotAborted name="StillNotAborted" abort_reason="{abort_reason}"/>
              </Inverter>
              <HoldStop name="StopForAbort" command="{command}"/>
            </Sequence>
            <!-- Cannot go on where it stands (too close to see, no room to turn): pass a corner it cannot
                 quite reach, or pull ahead, or back up, to the end. -->
            <SuccessIsRunning name="RecoverThenGoOn">
              <Sequence name="Recovery" memory="false">
                <Stuck name="Stuck" local_map="{local_map}" pose="{pose}" route="{route}" blind="{blind}"
                       telemetry="{telemetry}" recovering="{recovering}"/>
                <Selector name="AheadOrBack" memory="true">
                  <PassCorner name="PassCorner" local_map="{local_map}" pose="{pose}" route="{route}" blind="{blind}"
                              telemetry="{telemetry}" route_out="{route}"/>
                  <PullAhead name="PullAhead" local_map="{local_map}" pose="{pose}" route="{route}" route_out="{route}"/>
                  <BackUp name="Recover" pose="{pose}" telemetry="{telemetry}" local_map="{local_map}" command="{command}"
                          recovering="{recovering}" abort_reason="{abort_reason}"/>
                </Selector>
              </Sequence>
            </SuccessIsRunning>
            <SuccessIsRunning name="FollowThenGoOn">
              <SubTree ID="Follow" name="Follow" local_map="{local_map}" blind="{blind}" pose="{pose}"
                       route="{route}" telemetry="{telemetry}" sent="{sent}" winding="{winding}" command="{command}"
                       no_way="{no_way}" abort_reason="{abort_reason}" depth="{depth}"/>
            </SuccessIsRunning>
            <!-- Nothing above can act this tick (it should not last): hold STOP, and give up safely
                 if it does last. -->
            <Timeout name="NothingToDo" duration="10">
              <HoldStop name="HoldWhileNothingToDo" command="{command}"/>
            </Timeout>
          </Selector>
        </Sequence>
      </Actuate>
    </Sequence>
  </BehaviorTree>

  <!-- detect -> confirm static -> choose side -> scan-turn -> insert waypoint, on the map. -->
  <BehaviorTree ID="Avoidance">
    <Sequence name="Avoidance" memory="true">
      <PathBlocked name="PathBlocked" local_map="{local_map}" pose="{pose}" route="{route}" sent="{sent}"
                   telemetry="{telemetry}" obstacle_distance="{obstacle_distance}" obstacle_offset="{obstacle_offset}"/>
      <StopForObstacle name="StopAtObstacle" obstacle_distance="{obstacle_distance}"
                       obstacle_offset="{obstacle_offset}" command="{command}"/>
      <TrackStatic name="ConfirmStatic" local_map="{local_map}" pose="{pose}" route="{route}" scan="{scan}"
                   command="{command}" confirmed_distance="{confirmed_distance}"/>
      <!-- The back-ups here run to their end within this sequence: their `recovering` flag is for
           Stuck's recovery alone, so it is not wired. -->
      <Selector name="SeeItFirst" memory="true">
        <FarEnoughToSee name="FarEnoughToSee" confirmed_distance="{confirmed_distance}"/>
        <BackUp name="BackUpToSee" pose="{pose}" telemetry="{telemetry}" local_map="{local_map}" command="{command}"
                abort_reason="{abort_reason}"/>
      </Selector>
      <PlanDetour name="ChooseSide" local_map="{local_map}" pose="{pose}" route="{route}" detour="{detour}"
                  free_heading="{free_heading}" turn_side="{turn_side}" no_way="{no_way}"/>
      <Selector name="TurnOrMakeRoom" memory="true">
        <TurnToFree name="ScanTurn" pose="{pose}" telemetry="{telemetry}" sent="{sent}" local_map="{local_map}"
                    scan="{scan}" free_heading="{free_heading}" turn_side="{turn_side}" detour="{detour}"
                    command="{command}" abort_reason="{abort_reason}"/>
        <BackUp name="MakeRoom" pose="{pose}" telemetry="{telemetry}" local_map="{local_map}" command="{command}"
                abort_reason="{abort_reason}"/>
      </Selector>
      <InsertDetour name="InsertWaypoint" route="{route}" detour="{detour}" route_out="{route}"/>
    </Sequence>
  </BehaviorTree>

  <!-- SPEC 4 on the map: plan again when the leg ahead is blocked, turn only where the footprint
       has room, drive only where the camera sees and nothing is too close, faster while clear. -->
  <BehaviorTree ID="Follow">
    <Sequence name="FollowPath" memory="false">
      <NextWaypoint name="NextWaypoint" route="{route}" goal="{goal}"/>
      <Selector name="ArriveOrSteer" memory="false">
        <!-- What the waypoint asks for on arrival (each passes at once when it asks nothing):
             face its heading, hold still, its actions; a tree adds an action by a node here. -->
        <Sequence name="Arrive" memory="true">
          <WaypointReached name="WaypointReached" pose="{pose}" goal="{goal}" abreast="true"/>
          <StopRover name="StopAtWaypoint" command="{command}"/>
          <FaceWaypointHeading name="FaceHeading" pose="{pose}" telemetry="{telemetry}" sent="{sent}" goal="{goal}"
                               local_map="{local_map}" command="{command}" abort_reason="{abort_reason}"/>
          <WaitAtWaypoint name="WaitAtWaypoint" goal="{goal}" command="{command}"/>
          <SnapshotAtWaypoint name="Snapshot" goal="{goal}" pose="{pose}" depth="{depth}" route="{route}"/>
          <PopWaypoint name="PopWaypoint" route="{route}" route_out="{route}"/>
        </Sequence>
        <Sequence name="Steer" memory="false">
          <ReplanIfBlocked name="ReplanIfBlocked" local_map="{local_map}" pose="{pose}" route="{route}"
                           route_out="{route}" no_way="{no_way}"/>
          <Selector name="Aligned" memory="true">
            <HeadingAligned name="HeadingAligned" pose="{pose}" goal="{goal}" abreast="true"/>
            <Sequence name="Turn" memory="true">
              <RoomToTurn name="RoomToTurn" local_map="{local_map}" pose="{pose}" goal="{goal}"/>
              <TurnToBearing name="TurnToBearing" pose="{pose}" telemetry="{telemetry}" sent="{sent}"
                             goal="{goal}" winding="{winding}" local_map="{local_map}" command="{command}"
                             abort_reason="{abort_reason}"/>
            </Sequence>
          </Selector>
          <ForwardClear name="ForwardClear" local_map="{local_map}" pose="{pose}" route="{route}" blind="{blind}"
                        telemetry="{telemetry}"/>
          <KeepoutClear name="KeepoutClear" pose="{pose}" route="{route}"/>
          <SpeedLimit name="SpeedLimit" local_map="{local_map}" pose="{pose}" route="{route}" speed="{speed}"/>
          <SlowZoneLimit name="SlowZone" pose="{pose}" speed="{speed}" speed_out="{speed}"/>
          <DriveForward name="DriveForward" speed="{speed}" command="{command}"/>
        </Sequence>
      </Selector>
    </Sequence>
  </BehaviorTree>
</root>
