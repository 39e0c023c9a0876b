<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="CGain3" instantiationToken="{5d3e2a52-0b1e-4f0e-9f34-000000000003}"
                     description="Gain y = k u and accumulator x (orchestration FMI 3.0 test)" generationTool="uuv-cosim tests">
  <CoSimulation modelIdentifier="CGain3" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
    <Float64 name="time" valueReference="99" causality="independent" variability="continuous"/>
    <Float64 name="u" valueReference="0" causality="input" start="0"/>
    <Float64 name="k" valueReference="1" causality="parameter" variability="fixed" start="1"/>
    <Float64 name="y" valueReference="2" causality="output"/>
    <Float64 name="x" valueReference="3" causality="output"/>
    <Float64 name="fail_time" valueReference="4" causality="parameter" variability="fixed" start="1e300"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="2" dependencies="0"/>
    <Output valueReference="3" dependencies=""/>
  </ModelStructure>
</fmiModelDescription>
