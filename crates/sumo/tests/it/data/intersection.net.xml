<?xml version="1.0" encoding="UTF-8"?>

<!-- built by netconvert (SUMO 1.28.0) from `pherl sumo export configs/intersection.yaml` -->

<net version="1.20" junctionCornerDetail="5" limitTurnSpeed="5.50" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="100.00,100.00" convBoundary="0.00,0.00,200.00,200.00" origBoundary="-100.00,-100.00,100.00,100.00" projParameter="!"/>

    <edge id=":C_0" function="internal">
        <lane id=":C_0_0" index="0" speed="20.00" length="8.00" shape="101.60,92.80 101.60,104.00"/>
    </edge>
    <edge id=":C_1" function="internal">
        <lane id=":C_1_0" index="0" speed="20.00" length="8.00" shape="96.00,98.40 107.20,98.40"/>
    </edge>

    <edge id="east_out" from="C" to="E" priority="2" length="100.00">
        <lane id="east_out_0" index="0" speed="20.00" length="100.00" shape="107.20,98.40 200.00,98.40"/>
    </edge>
    <edge id="north_out" from="C" to="N" priority="1" length="100.00">
        <lane id="north_out_0" index="0" speed="20.00" length="100.00" shape="101.60,104.00 101.60,200.00"/>
    </edge>
    <edge id="south_in" from="S" to="C" priority="1" length="100.00">
        <lane id="south_in_0" index="0" speed="20.00" length="100.00" shape="101.60,0.00 101.60,92.80"/>
    </edge>
    <edge id="west_in" from="W" to="C" priority="2" length="100.00">
        <lane id="west_in_0" index="0" speed="20.00" length="100.00" shape="0.00,98.40 96.00,98.40"/>
    </edge>

    <junction id="C" type="priority" x="100.00" y="100.00" incLanes="south_in_0 west_in_0" intLanes=":C_0_0 :C_1_0" shape="100.00,104.00 103.20,104.00 103.64,101.78 104.20,101.00 104.98,100.44 105.98,100.11 107.20,100.00 107.20,96.80 104.98,96.36 104.20,95.80 103.64,95.02 103.31,94.02 103.20,92.80 100.00,92.80 99.56,95.02 99.00,95.80 98.22,96.36 97.22,96.69 96.00,96.80 96.00,100.00 98.22,100.44 99.00,101.00 99.56,101.78 99.89,102.78">
        <request index="0" response="10" foes="10" cont="0"/>
        <request index="1" response="00" foes="01" cont="0"/>
    </junction>
    <junction id="E" type="dead_end" x="200.00" y="100.00" incLanes="east_out_0" intLanes="" shape="200.00,96.80 200.00,100.00"/>
    <junction id="N" type="dead_end" x="100.00" y="200.00" incLanes="north_out_0" intLanes="" shape="103.20,200.00 100.00,200.00"/>
    <junction id="S" type="dead_end" x="100.00" y="0.00" incLanes="" intLanes="" shape="100.00,0.00 103.20,0.00"/>
    <junction id="W" type="dead_end" x="0.00" y="100.00" incLanes="" intLanes="" shape="0.00,100.00 0.00,96.80"/>

    <connection from="south_in" to="north_out" fromLane="0" toLane="0" length="8.00" via=":C_0_0" dir="s" state="m"/>
    <connection from="west_in" to="east_out" fromLane="0" toLane="0" length="8.00" via=":C_1_0" dir="s" state="M"/>

    <connection from=":C_0" to="north_out" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_1" to="east_out" fromLane="0" toLane="0" dir="s" state="M"/>

</net>
