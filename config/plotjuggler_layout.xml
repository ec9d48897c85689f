<?xml version='1.0' encoding='UTF-8'?>
<!-- PlotJuggler layout for the sensorless_speed suite: omega vs omega_hat, the
     error, the excitation and the diagnostics level of speed_estimator.
     Open with: plotjuggler -l config/plotjuggler_layout.xml (live: "ROS2 Topic
     Subscriber" streamer; a bag: File > Load Data, the .mcap or .db3 file). -->
<root>
 <tabbed_widget name="Main Window" parent="main_window">
  <Tab tab_name="speed estimate" containers="1">
   <Container>
    <DockSplitter orientation="-" count="4" sizes="0.4;0.2;0.2;0.2">
     <DockArea name="omega and omega_hat [rad/s]">
      <plot flip_y="false" mode="TimeSeries" style="Lines" flip_x="false">
       <range bottom="0" left="0" top="1" right="1"/>
       <limitY/>
       <curve name="/motor/joint_state/rotor/velocity" color="#000000"/>
       <curve name="/estimator/speed/twist/twist/angular/z" color="#1f77b4"/>
      </plot>
     </DockArea>
     <DockArea name="error omega - omega_hat [rad/s] (1 Hz)">
      <plot flip_y="false" mode="TimeSeries" style="LinesAndDots" flip_x="false">
       <range bottom="0" left="0" top="1" right="1"/>
       <limitY/>
       <curve name="/diagnostics/pmsm/speed_estimator: speed estimate/error" color="#d62728"/>
      </plot>
     </DockArea>
     <DockArea name="excitation (share of samples above the noise floor)">
      <plot flip_y="false" mode="TimeSeries" style="LinesAndDots" flip_x="false">
       <range bottom="0" left="0" top="1" right="1"/>
       <limitY/>
       <curve name="/diagnostics/pmsm/speed_estimator: speed estimate/excitation" color="#2ca02c"/>
      </plot>
     </DockArea>
     <DockArea name="diagnostics level (0 OK, 1 WARN, 2 ERROR, 3 STALE)">
      <plot flip_y="false" mode="TimeSeries" style="Dots" flip_x="false">
       <range bottom="0" left="0" top="1" right="1"/>
       <limitY/>
       <curve name="/diagnostics/pmsm/speed_estimator: speed estimate/level" color="#ff7f0e"/>
      </plot>
     </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <currentTabIndex index="0"/>
 </tabbed_widget>
 <use_relative_time_offset enabled="1"/>
 <Plugins>
  <plugin ID="ROS2 Topic Subscriber">
   <use_header_stamp value="true"/>
   <discard_large_arrays value="false"/>
   <max_array_size value="1000"/>
   <selected_topics>
    <topic name="/estimator/speed"/>
    <topic name="/motor/joint_state"/>
    <topic name="/diagnostics"/>
   </selected_topics>
  </plugin>
 </Plugins>
</root>
