<?xml version="1.0" encoding="UTF-8"?>
<!-- A straight two-lane urban road, 4 m lanes at 20 m/s, with a 2 m sidewalk on each side
     (lane 0 of each edge). "in"/"out" carry the car eastwards; "back_in"/"back_out" are the
     oncoming direction. -->
<edges>
  <edge id="in" from="W" to="C" numLanes="1" speed="20" width="4" sidewalkWidth="2"/>
  <edge id="out" from="C" to="E" numLanes="1" speed="20" width="4" sidewalkWidth="2"/>
  <edge id="back_in" from="E" to="C" numLanes="1" speed="20" width="4" sidewalkWidth="2"/>
  <edge id="back_out" from="C" to="W" numLanes="1" speed="20" width="4" sidewalkWidth="2"/>
</edges>
