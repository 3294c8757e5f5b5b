<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="pendulum" guid="{fnn-hil-pendulum-e46486f8a0741b24}" description="Planetary inverted pendulum, thesis eq. (22), with viscous friction and input saturation" generationTool="fnn-hil" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="pendulum_fmu" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" canInterpolateInputs="false" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" providesDirectionalDerivative="false"/>
  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.001"/>
  <ModelVariables>
    <ScalarVariable name="theta" valueReference="0" description="pendulum angle from upright" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="theta_dot" valueReference="1" description="angular velocity" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="theta_ddot" valueReference="2" description="angular acceleration at the current input" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="u" valueReference="3" description="input: motor torque (eq. 22) or volts (rig-like)" causality="input" variability="continuous"><Real start="0.0"/></ScalarVariable>
    <ScalarVariable name="a" valueReference="4" description="gravity term of eq. (22)" causality="parameter" variability="fixed" initial="exact"><Real start="149.3003"/></ScalarVariable>
    <ScalarVariable name="b" valueReference="5" description="input gain of eq. (22) (k_v for volts)" causality="parameter" variability="fixed" initial="exact"><Real start="2214.3"/></ScalarVariable>
    <ScalarVariable name="c" valueReference="6" description="viscous friction" causality="parameter" variability="fixed" initial="exact"><Real start="0.0"/></ScalarVariable>
    <ScalarVariable name="u_max" valueReference="7" description="input saturation |u| &lt;= u_max (0: none)" causality="parameter" variability="fixed" initial="exact"><Real start="0.0"/></ScalarVariable>
    <ScalarVariable name="theta_start" valueReference="8" description="initial angle" causality="parameter" variability="fixed" initial="exact"><Real start="0.0"/></ScalarVariable>
    <ScalarVariable name="theta_dot_start" valueReference="9" description="initial angular velocity" causality="parameter" variability="fixed" initial="exact"><Real start="0.0"/></ScalarVariable>
    <ScalarVariable name="step" valueReference="10" description="largest internal RK4 step" causality="parameter" variability="fixed" initial="exact"><Real start="0.001"/></ScalarVariable>
    <ScalarVariable name="fail_at" valueReference="12" description="fault injection: doStep fails from this time on (0: never)" causality="parameter" variability="fixed" initial="exact"><Real start="0.0"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1"/>
      <Unknown index="2"/>
      <Unknown index="3"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="1"/>
      <Unknown index="2"/>
      <Unknown index="3"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
