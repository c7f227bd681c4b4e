<?xml version="1.0" encoding="UTF-8"?>
<!-- Demand types for the crosswalk (loaded with the network; the env adds the car and the person).
     car: 5 m x 2 m, 4 m/s^2 throttle and 8 m/s^2 braking (runtime/crosswalk/scene.py), sigma 0
       (the agent drives it; SUMO's own safety checks are switched off with speedMode 0).
     ped_well_behaved: a 0.6 m x 0.6 m pedestrian at 1.4 m/s (no speed spread, so it stays in the
       rules' mode range) that obeys the pedestrian signal: SUMO's default junction model.
     ped_jaywalking: the same pedestrian with SUMO's junction-model parameters set so that it
       ignores the signal (jmDriveAfterRedTime: red counts as passable for that long) and
       approaching cars (jmIgnoreFoeProb 1 for foes slower than jmIgnoreFoeSpeed). -->
<additional>
  <vType id="car" vClass="passenger" length="5" width="2" minGap="0" accel="4" decel="8"
         emergencyDecel="8" maxSpeed="20" sigma="0" speedDev="0"/>
  <vType id="ped_well_behaved" vClass="pedestrian" length="0.6" width="0.6" minGap="0"
         maxSpeed="1.4" speedDev="0"/>
  <vType id="ped_jaywalking" vClass="pedestrian" length="0.6" width="0.6" minGap="0"
         maxSpeed="1.4" speedDev="0"
         jmDriveAfterRedTime="100000" jmIgnoreFoeProb="1" jmIgnoreFoeSpeed="20"/>
  <route id="through" edges="in out"/>
</additional>
