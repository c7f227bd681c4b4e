<?xml version="1.0" encoding="UTF-8"?>
<!-- The crosswalk's nodes (netconvert plain XML). World frame: x along the road, y across it,
     the same numbers as runtime/crosswalk/scene.py with y mirrored (SUMO's y points north):
     the node line y = 2 is the centre line, so the car's lane is centred on y = 0, the near kerb
     is y = -2 and the far kerb y = 6. The signalised zebra crossing is at node C, x = 60. -->
<nodes>
  <node id="W" x="0" y="2" type="priority"/>
  <node id="C" x="60" y="2" type="traffic_light" tl="C"/>
  <node id="E" x="160" y="2" type="priority"/>
</nodes>
