<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="pendulum" instantiationToken="{fnn-hil-pendulum-e46486f8a0741b24}" description="Planetary inverted pendulum, thesis eq. (22), with viscous friction and input saturation" generationTool="fnn-hil" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="pendulum_fmu" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUState="true" canSerializeFMUState="true" providesIntermediateUpdate="false" canReturnEarlyAfterIntermediateUpdate="false" hasEventMode="false"/>
  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.001"/>
  <ModelVariables>
    <Float64 name="theta" valueReference="0" description="pendulum angle from upright" causality="output" variability="continuous" initial="calculated"/>
    <Float64 name="theta_dot" valueReference="1" description="angular velocity" causality="output" variability="continuous" initial="calculated"/>
    <Float64 name="theta_ddot" valueReference="2" description="angular acceleration at the current input" causality="output" variability="continuous" initial="calculated"/>
    <Float64 name="u" valueReference="3" description="input: motor torque (eq. 22) or volts (rig-like)" causality="input" variability="continuous" start="0.0"/>
    <Float64 name="a" valueReference="4" description="gravity term of eq. (22)" causality="parameter" variability="fixed" initial="exact" start="149.3003"/>
    <Float64 name="b" valueReference="5" description="input gain of eq. (22) (k_v for volts)" causality="parameter" variability="fixed" initial="exact" start="2214.3"/>
    <Float64 name="c" valueReference="6" description="viscous friction" causality="parameter" variability="fixed" initial="exact" start="0.0"/>
    <Float64 name="u_max" valueReference="7" description="input saturation |u| &lt;= u_max (0: none)" causality="parameter" variability="fixed" initial="exact" start="0.0"/>
    <Float64 name="theta_start" valueReference="8" description="initial angle" causality="parameter" variability="fixed" initial="exact" start="0.0"/>
    <Float64 name="theta_dot_start" valueReference="9" description="initial angular velocity" causality="parameter" variability="fixed" initial="exact" start="0.0"/>
    <Float64 name="step" valueReference="10" description="largest internal RK4 step" causality="parameter" variability="fixed" initial="exact" start="0.001"/>
    <Float64 name="time" valueReference="11" description="simulation time" causality="independent" variability="continuous"/>
    <Float64 name="fail_at" valueReference="12" description="fault injection: doStep fails from this time on (0: never)" causality="parameter" variability="fixed" initial="exact" start="0.0"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="0"/>
    <Output valueReference="1"/>
    <Output valueReference="2"/>
    <InitialUnknown valueReference="0"/>
    <InitialUnknown valueReference="1"/>
    <InitialUnknown valueReference="2"/>
  </ModelStructure>
</fmiModelDescription>
