<?xml version='1.0' encoding='UTF-8'?>
<!-- fieldkit: PlotJuggler layout for the SI MCAP of `fieldkit export` (docs/export.md).
     Open the MCAP first, then File > Load layout; curves are /fieldkit/<channel>/value. -->
<root>
 <tabbed_widget name="Main Window" parent="main_window">
  <Tab tab_name="body" containers="1">
   <Container>
    <DockSplitter orientation="-" sizes="0.333333;0.333333;0.333333" count="3">
     <DockArea name="body_acc [m/s^2]">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="50.000000" top="1.000000" bottom="-1.000000"/>
       <limitY/>
       <curve name="/fieldkit/body_acc/value" color="#1f77b4"/>
      </plot>
     </DockArea>
     <DockArea name="pitch [rad]">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="50.000000" top="1.000000" bottom="-1.000000"/>
       <limitY/>
       <curve name="/fieldkit/pitch/value" color="#1f77b4"/>
      </plot>
     </DockArea>
     <DockArea name="roll [rad]">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="50.000000" top="1.000000" bottom="-1.000000"/>
       <limitY/>
       <curve name="/fieldkit/roll/value" color="#1f77b4"/>
      </plot>
     </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <Tab tab_name="corner accelerations" containers="1">
   <Container>
    <DockSplitter orientation="-" sizes="0.250000;0.250000;0.250000;0.250000" count="4">
     <DockArea name="corner_acc_fl [m/s^2]">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="50.000000" top="1.000000" bottom="-1.000000"/>
       <limitY/>
       <curve name="/fieldkit/corner_acc_fl/value" color="#1f77b4"/>
      </plot>
     </DockArea>
     <DockArea name="corner_acc_fr [m/s^2]">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="50.000000" top="1.000000" bottom="-1.000000"/>
       <limitY/>
       <curve name="/fieldkit/corner_acc_fr/value" color="#1f77b4"/>
      </plot>
     </DockArea>
     <DockArea name="corner_acc_rl [m/s^2]">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="50.000000" top="1.000000" bottom="-1.000000"/>
       <limitY/>
       <curve name="/fieldkit/corner_acc_rl/value" color="#1f77b4"/>
      </plot>
     </DockArea>
     <DockArea name="corner_acc_rr [m/s^2]">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="50.000000" top="1.000000" bottom="-1.000000"/>
       <limitY/>
       <curve name="/fieldkit/corner_acc_rr/value" color="#1f77b4"/>
      </plot>
     </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <Tab tab_name="deflections" containers="1">
   <Container>
    <DockSplitter orientation="-" sizes="1.000000" count="1">
     <DockArea name="defl [m]">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="50.000000" top="1.000000" bottom="-1.000000"/>
       <limitY/>
       <curve name="/fieldkit/defl_fl/value" color="#1f77b4"/>
       <curve name="/fieldkit/defl_fr/value" color="#d62728"/>
       <curve name="/fieldkit/defl_rl/value" color="#2ca02c"/>
       <curve name="/fieldkit/defl_rr/value" color="#ff7f0e"/>
      </plot>
     </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <Tab tab_name="pressures" containers="1">
   <Container>
    <DockSplitter orientation="-" sizes="1.000000" count="1">
     <DockArea name="pressure [Pa]">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="50.000000" top="1.000000" bottom="-1.000000"/>
       <limitY/>
       <curve name="/fieldkit/pressure_fl/value" color="#1f77b4"/>
       <curve name="/fieldkit/pressure_fr/value" color="#d62728"/>
       <curve name="/fieldkit/pressure_rl/value" color="#2ca02c"/>
       <curve name="/fieldkit/pressure_rr/value" color="#ff7f0e"/>
      </plot>
     </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <currentTabIndex index="0"/>
 </tabbed_widget>
 <use_relative_time_offset enabled="1"/>
 <Plugins>
  <plugin ID="DataLoad MCAP"/>
 </Plugins>
 <customMathEquations/>
 <snippets/>
</root>
