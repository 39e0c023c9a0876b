<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="1.0" modelName="CGain1" modelIdentifier="CGain1"
                     guid="{5d3e2a52-0b1e-4f0e-9f34-000000000001}" numberOfContinuousStates="0"
                     numberOfEventIndicators="0" generationTool="uuv-cosim tests"
                     description="Gain y = k u and accumulator x (orchestration FMI 1.0 test)">
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input" variability="continuous"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="k" valueReference="1" causality="internal" variability="parameter"><Real start="1"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="2" causality="output" variability="continuous"><Real/></ScalarVariable>
    <ScalarVariable name="x" valueReference="3" causality="output" variability="continuous"><Real/></ScalarVariable>
    <ScalarVariable name="fail_time" valueReference="4" causality="internal" variability="parameter"><Real start="1e300"/></ScalarVariable>
  </ModelVariables>
  <Implementation>
    <CoSimulation_StandAlone>
      <Capabilities canHandleVariableCommunicationStepSize="true" canHandleEvents="true"/>
    </CoSimulation_StandAlone>
  </Implementation>
</fmiModelDescription>
