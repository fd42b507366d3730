<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="pi" guid="{gradbed-test-pi}" variableNamingConvention="flat">
  @INTERFACE@
  <UnitDefinitions>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <SimpleType name="Acceleration"><Real quantity="Acceleration" unit="m/s2"/></SimpleType>
  </TypeDefinitions>
  <ModelVariables>
    <ScalarVariable name="speed_mps" valueReference="1" causality="input" variability="continuous"><Real unit="m/s" start="0"/></ScalarVariable>
    <ScalarVariable name="reference_mps" valueReference="2" causality="input" variability="continuous"><Real unit="m/s" start="0"/></ScalarVariable>
    <ScalarVariable name="pedal" valueReference="3" causality="output" variability="discrete" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="brake" valueReference="4" causality="output" variability="discrete" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="u" valueReference="5" causality="output" variability="discrete" initial="calculated"><Real declaredType="Acceleration"/></ScalarVariable>
    <ScalarVariable name="kp" valueReference="6" causality="parameter" variability="fixed" initial="exact"><Real start="0.5"/></ScalarVariable>
    <ScalarVariable name="ki" valueReference="7" causality="parameter" variability="fixed" initial="exact"><Real start="0.1"/></ScalarVariable>
    <ScalarVariable name="fail_at_s" valueReference="8" causality="parameter" variability="fixed" initial="exact"><Real unit="s" start="-1"/></ScalarVariable>
    <ScalarVariable name="fail_status" valueReference="9" causality="parameter" variability="fixed" initial="exact"><Integer start="3"/></ScalarVariable>
    <ScalarVariable name="grade_in" valueReference="10" causality="input" variability="continuous"><Real unit="rad" start="0"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="3"/><Unknown index="4"/><Unknown index="5"/></Outputs>
  </ModelStructure>
</fmiModelDescription>
