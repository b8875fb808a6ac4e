"""The core values every layer stands on: the parameters, the frames, the clock, errors, inputs,
waypoints, the route, the mission record and the blackboard keys. It imports nothing else of aroa_bt."""
