<?xml version="1.0" encoding="UTF-8"?>
<routes>
    <vType id="car" vClass="passenger" carFollowModel="Krauss" accel="4" decel="4" sigma="0.5" tau="1" length="5" minGap="2.5" maxSpeed="20" speedFactor="1" speedDev="0"/>
    <route id="we" edges="west_in east_out"/>
    <route id="sn" edges="south_in north_out"/>
    <vehicle id="v0" type="car" route="we" depart="0" departLane="0" departSpeed="max" departPos="base"/>
    <vehicle id="v1" type="car" depart="1" departSpeed="10">
        <route edges="south_in north_out"/>
    </vehicle>
    <flow id="f" type="car" route="sn" begin="2" end="40" period="4" departSpeed="speedLimit"/>
    <flow id="g" type="car" route="we" begin="3" number="5" vehsPerHour="1800"/>
</routes>
