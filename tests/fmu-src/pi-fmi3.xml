<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="pi" instantiationToken="{gradbed-test-pi}">
  @INTERFACE@
  <UnitDefinitions>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <Float64Type name="Acceleration" quantity="Acceleration" unit="m/s2"/>
  </TypeDefinitions>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="speed_mps" valueReference="1" causality="input" variability="continuous" unit="m/s" start="0"/>
    <Float64 name="reference_mps" valueReference="2" causality="input" variability="continuous" unit="m/s" start="0"/>
    <Float64 name="pedal" valueReference="3" causality="output" variability="discrete" initial="calculated"/>
    <Float64 name="brake" valueReference="4" causality="output" variability="discrete" initial="calculated"/>
    <Float64 name="u" valueReference="5" causality="output" variability="discrete" initial="calculated" declaredType="Acceleration"/>
    <Float64 name="kp" valueReference="6" causality="parameter" variability="fixed" start="0.5"/>
    <Float64 name="ki" valueReference="7" causality="parameter" variability="fixed" start="0.1"/>
    <Float64 name="fail_at_s" valueReference="8" causality="parameter" variability="fixed" unit="s" start="-1"/>
    <Int32 name="fail_status" valueReference="9" causality="parameter" variability="fixed" start="3"/>
    <Float64 name="grade_in" valueReference="10" causality="input" variability="continuous" unit="rad" start="0"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="3"/><Output valueReference="4"/><Output valueReference="5"/>
  </ModelStructure>
</fmiModelDescription>
