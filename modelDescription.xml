<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="LT-CAR"
  guid="{337b7bff-c23d-517d-bcba-5a789872a68a}"
  description="Single-track rigid car with Pacejka tires and load transfer from holonomic constraints (Rucco, Notarstefano, Hauser), with the LT2-CAR and bicycle variants"
  generationTool="ltcar fmu_src (hand written C)"
  version="0.1.0"
  variableNamingConvention="structured"
  numberOfEventIndicators="0">

  <ModelExchange modelIdentifier="ltcar" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="true" completedIntegratorStepNotNeeded="true" canNotUseMemoryManagementFunctions="false">
    <SourceFiles>
      <File name="ltcar_model.c"/>
      <File name="ltcar_integrator.c"/>
      <File name="ltcar_variables.c"/>
      <File name="instance.c"/>
      <File name="fmi2Functions.c"/>
    </SourceFiles>
  </ModelExchange>

  <CoSimulation modelIdentifier="ltcar" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="true" maxOutputDerivativeOrder="0" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="true" canNotUseMemoryManagementFunctions="false">
    <SourceFiles>
      <File name="ltcar_model.c"/>
      <File name="ltcar_integrator.c"/>
      <File name="ltcar_variables.c"/>
      <File name="instance.c"/>
      <File name="fmi2Functions.c"/>
    </SourceFiles>
  </CoSimulation>

  <UnitDefinitions>
    <Unit name="1"/>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="kg"><BaseUnit kg="1"/></Unit>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit>
    <Unit name="rad"><BaseUnit rad="1"/><DisplayUnit name="deg" factor="57.29577951308232"/></Unit>
    <Unit name="rad/s"><BaseUnit s="-1" rad="1"/><DisplayUnit name="deg/s" factor="57.29577951308232"/></Unit>
    <Unit name="rad/s2"><BaseUnit s="-2" rad="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/><DisplayUnit name="km/h" factor="3.6"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="kg.m2"><BaseUnit kg="1" m="2"/></Unit>
    <Unit name="kg2.m2"><BaseUnit kg="2" m="2"/></Unit>
  </UnitDefinitions>

  <TypeDefinitions>
    <SimpleType name="ModelVariant" description="Which car model the FMU evaluates">
      <Enumeration>
        <Item name="lt_car" value="1" description="LT-CAR: Pacejka combined-slip tires, normal loads from the extended mass matrix"/>
        <Item name="lt2_car" value="2" description="LT2-CAR: lateral tire force linear in the slip angle (slope at zero slip), pure-slip longitudinal force, decoupled; load transfer kept"/>
        <Item name="bicycle" value="3" description="Bicycle model of Appendix B: Pacejka tires, static normal loads"/>
      </Enumeration>
    </SimpleType>
    <SimpleType name="LossFunctionForm" description="Form of the combined-slip loss functions of Appendix A">
      <Enumeration>
        <Item name="standard" value="1" description="Magic Formula: B = r_1 / sqrt(1 + r_2^2 s^2)"/>
        <Item name="printed" value="2" description="As printed in the paper: B = r_1 / (1 + r_2^2 s^2)"/>
      </Enumeration>
    </SimpleType>
  </TypeDefinitions>

  <LogCategories>
    <Category name="logEvents" description="Initialization, mode changes, resets and state save/restore"/>
    <Category name="logStatusWarning" description="Warnings, such as a lifted (negative-load) axle"/>
    <Category name="logStatusDiscard" description="Calls that returned fmi2Discard"/>
    <Category name="logStatusError" description="Errors: invalid arguments, invalid call sequences, model evaluation failures"/>
    <Category name="logStatusFatal" description="Fatal errors"/>
    <Category name="logCalls" description="Every FMI function call"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.01" tolerance="1e-8"/>

  <ModelVariables>
    <!-- 1 --><ScalarVariable name="x" valueReference="0" causality="output" variability="continuous" initial="exact" description="North position of the rear contact point (body-frame origin)">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- 2 --><ScalarVariable name="y" valueReference="1" causality="output" variability="continuous" initial="exact" description="East position of the rear contact point">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- 3 --><ScalarVariable name="psi" valueReference="2" causality="output" variability="continuous" initial="exact" description="Yaw angle, positive turning right (NED, z down)">
      <Real unit="rad" displayUnit="deg" start="0"/>
    </ScalarVariable>
    <!-- 4 --><ScalarVariable name="v_x" valueReference="3" causality="output" variability="continuous" initial="exact" description="Longitudinal velocity of the rear contact point, body frame">
      <Real unit="m/s" displayUnit="km/h" start="20"/>
    </ScalarVariable>
    <!-- 5 --><ScalarVariable name="v_y" valueReference="4" causality="output" variability="continuous" initial="exact" description="Lateral velocity of the rear contact point, body frame (positive right)">
      <Real unit="m/s" displayUnit="km/h" start="0"/>
    </ScalarVariable>
    <!-- 6 --><ScalarVariable name="psi_dot" valueReference="5" causality="output" variability="continuous" initial="exact" description="Yaw rate, positive for a right turn">
      <Real unit="rad/s" displayUnit="deg/s" start="0"/>
    </ScalarVariable>
    <!-- 7 --><ScalarVariable name="der(x)" valueReference="6" causality="local" variability="continuous" initial="calculated" description="Time derivative of x">
      <Real unit="m/s" derivative="1"/>
    </ScalarVariable>
    <!-- 8 --><ScalarVariable name="der(y)" valueReference="7" causality="local" variability="continuous" initial="calculated" description="Time derivative of y">
      <Real unit="m/s" derivative="2"/>
    </ScalarVariable>
    <!-- 9 --><ScalarVariable name="der(psi)" valueReference="8" causality="local" variability="continuous" initial="calculated" description="Time derivative of psi">
      <Real unit="rad/s" derivative="3"/>
    </ScalarVariable>
    <!-- 10 --><ScalarVariable name="der(v_x)" valueReference="9" causality="local" variability="continuous" initial="calculated" description="Time derivative of v_x">
      <Real unit="m/s2" derivative="4"/>
    </ScalarVariable>
    <!-- 11 --><ScalarVariable name="der(v_y)" valueReference="10" causality="local" variability="continuous" initial="calculated" description="Time derivative of v_y">
      <Real unit="m/s2" derivative="5"/>
    </ScalarVariable>
    <!-- 12 --><ScalarVariable name="der(psi_dot)" valueReference="11" causality="local" variability="continuous" initial="calculated" description="Time derivative of psi_dot">
      <Real unit="rad/s2" derivative="6"/>
    </ScalarVariable>
    <!-- 13 --><ScalarVariable name="delta" valueReference="12" causality="input" variability="continuous" description="Front wheel steering angle, positive steers right, |delta| &lt;= pi/2">
      <Real unit="rad" displayUnit="deg" min="-1.5707963267948966" max="1.5707963267948966" start="0"/>
    </ScalarVariable>
    <!-- 14 --><ScalarVariable name="kappa_front" valueReference="13" causality="input" variability="continuous" description="Longitudinal slip of the front tire (&gt;0 traction, &lt;0 braking)">
      <Real unit="1" min="-1" max="1" start="0"/>
    </ScalarVariable>
    <!-- 15 --><ScalarVariable name="kappa_rear" valueReference="14" causality="input" variability="continuous" description="Longitudinal slip of the rear tire (&gt;0 traction, &lt;0 braking)">
      <Real unit="1" min="-1" max="1" start="0"/>
    </ScalarVariable>
    <!-- 16 --><ScalarVariable name="v" valueReference="15" causality="output" variability="continuous" initial="calculated" description="Speed of the rear contact point, sqrt(v_x^2+v_y^2)">
      <Real unit="m/s" displayUnit="km/h"/>
    </ScalarVariable>
    <!-- 17 --><ScalarVariable name="beta" valueReference="16" causality="output" variability="continuous" initial="calculated" description="Vehicle side slip angle at the rear contact point, atan(v_y/v_x)">
      <Real unit="rad" displayUnit="deg"/>
    </ScalarVariable>
    <!-- 18 --><ScalarVariable name="a_x" valueReference="17" causality="output" variability="continuous" initial="calculated" description="Longitudinal acceleration of the rear contact point, body frame: der(v_x) - v_y psi_dot">
      <Real unit="m/s2"/>
    </ScalarVariable>
    <!-- 19 --><ScalarVariable name="a_y" valueReference="18" causality="output" variability="continuous" initial="calculated" description="Lateral acceleration of the rear contact point, body frame: der(v_y) + v_x psi_dot">
      <Real unit="m/s2"/>
    </ScalarVariable>
    <!-- 20 --><ScalarVariable name="load_front" valueReference="19" causality="output" variability="continuous" initial="calculated" description="Front axle normal load, positive in compression (= -f_fz)">
      <Real unit="N"/>
    </ScalarVariable>
    <!-- 21 --><ScalarVariable name="load_rear" valueReference="20" causality="output" variability="continuous" initial="calculated" description="Rear axle normal load, positive in compression (= -f_rz)">
      <Real unit="N"/>
    </ScalarVariable>
    <!-- 22 --><ScalarVariable name="tire_force_front_x" valueReference="21" causality="output" variability="continuous" initial="calculated" description="Front tire longitudinal force, steered wheel frame">
      <Real unit="N"/>
    </ScalarVariable>
    <!-- 23 --><ScalarVariable name="tire_force_front_y" valueReference="22" causality="output" variability="continuous" initial="calculated" description="Front tire lateral force, steered wheel frame (positive right)">
      <Real unit="N"/>
    </ScalarVariable>
    <!-- 24 --><ScalarVariable name="tire_force_rear_x" valueReference="23" causality="output" variability="continuous" initial="calculated" description="Rear tire longitudinal force, body frame">
      <Real unit="N"/>
    </ScalarVariable>
    <!-- 25 --><ScalarVariable name="tire_force_rear_y" valueReference="24" causality="output" variability="continuous" initial="calculated" description="Rear tire lateral force, body frame (positive right)">
      <Real unit="N"/>
    </ScalarVariable>
    <!-- 26 --><ScalarVariable name="beta_front" valueReference="25" causality="output" variability="continuous" initial="calculated" description="Front tire slip angle, atan(v_cy/v_cx) of the front contact point in the steered wheel frame">
      <Real unit="rad" displayUnit="deg"/>
    </ScalarVariable>
    <!-- 27 --><ScalarVariable name="beta_rear" valueReference="26" causality="output" variability="continuous" initial="calculated" description="Rear tire slip angle, atan(v_cy/v_cx) of the rear contact point (= beta)">
      <Real unit="rad" displayUnit="deg"/>
    </ScalarVariable>
    <!-- 28 --><ScalarVariable name="mu_front_x" valueReference="27" causality="output" variability="continuous" initial="calculated" description="Front longitudinal force coefficient, wheel frame">
      <Real unit="1"/>
    </ScalarVariable>
    <!-- 29 --><ScalarVariable name="mu_front_y" valueReference="28" causality="output" variability="continuous" initial="calculated" description="Front lateral force coefficient, wheel frame">
      <Real unit="1"/>
    </ScalarVariable>
    <!-- 30 --><ScalarVariable name="mu_rear_x" valueReference="29" causality="output" variability="continuous" initial="calculated" description="Rear longitudinal force coefficient">
      <Real unit="1"/>
    </ScalarVariable>
    <!-- 31 --><ScalarVariable name="mu_rear_y" valueReference="30" causality="output" variability="continuous" initial="calculated" description="Rear lateral force coefficient">
      <Real unit="1"/>
    </ScalarVariable>
    <!-- 32 --><ScalarVariable name="mu_front_x_body" valueReference="31" causality="output" variability="continuous" initial="calculated" description="Front longitudinal force coefficient rotated into the body frame (the paper's tilde mu_fx)">
      <Real unit="1"/>
    </ScalarVariable>
    <!-- 33 --><ScalarVariable name="mu_front_y_body" valueReference="32" causality="output" variability="continuous" initial="calculated" description="Front lateral force coefficient rotated into the body frame (the paper's tilde mu_fy)">
      <Real unit="1"/>
    </ScalarVariable>
    <!-- 34 --><ScalarVariable name="det_extended_mass_matrix" valueReference="33" causality="output" variability="continuous" initial="calculated" description="Determinant of the 5x5 extended mass matrix of (12); bicycle variant: of its 3x3 mass matrix">
      <Real unit="kg2.m2"/>
    </ScalarVariable>
    <!-- 35 --><ScalarVariable name="m" valueReference="34" causality="parameter" variability="tunable" initial="exact" description="Vehicle mass">
      <Real unit="kg" start="1480"/>
    </ScalarVariable>
    <!-- 36 --><ScalarVariable name="a" valueReference="35" causality="parameter" variability="tunable" initial="exact" description="Distance from the centre of mass to the front contact point">
      <Real unit="m" start="1.421"/>
    </ScalarVariable>
    <!-- 37 --><ScalarVariable name="b" valueReference="36" causality="parameter" variability="tunable" initial="exact" description="Distance from the rear contact point to the centre of mass">
      <Real unit="m" start="1.029"/>
    </ScalarVariable>
    <!-- 38 --><ScalarVariable name="h" valueReference="37" causality="parameter" variability="tunable" initial="exact" description="Height of the centre of mass above the ground">
      <Real unit="m" start="0.42"/>
    </ScalarVariable>
    <!-- 39 --><ScalarVariable name="I_zz" valueReference="38" causality="parameter" variability="tunable" initial="exact" description="Yaw moment of inertia about the centre of mass">
      <Real unit="kg.m2" start="1950"/>
    </ScalarVariable>
    <!-- 40 --><ScalarVariable name="I_xz" valueReference="39" causality="parameter" variability="tunable" initial="exact" description="Product of inertia: entry (1,3) of the body inertia tensor I_b">
      <Real unit="kg.m2" start="-50"/>
    </ScalarVariable>
    <!-- 41 --><ScalarVariable name="g" valueReference="40" causality="parameter" variability="tunable" initial="exact" description="Gravitational acceleration">
      <Real unit="m/s2" start="9.81"/>
    </ScalarVariable>
    <!-- 42 --><ScalarVariable name="d_x_front" valueReference="41" causality="parameter" variability="tunable" initial="exact" description="Pure longitudinal Magic Formula peak factor, front tire">
      <Real unit="1" start="1.381"/>
    </ScalarVariable>
    <!-- 43 --><ScalarVariable name="c_x_front" valueReference="42" causality="parameter" variability="tunable" initial="exact" description="Pure longitudinal shape factor, front tire">
      <Real unit="1" start="1.61"/>
    </ScalarVariable>
    <!-- 44 --><ScalarVariable name="b_x_front" valueReference="43" causality="parameter" variability="tunable" initial="exact" description="Pure longitudinal stiffness factor, front tire">
      <Real unit="1" start="11.696"/>
    </ScalarVariable>
    <!-- 45 --><ScalarVariable name="e_x_front" valueReference="44" causality="parameter" variability="tunable" initial="exact" description="Pure longitudinal curvature factor, front tire">
      <Real unit="1" start="0.0263"/>
    </ScalarVariable>
    <!-- 46 --><ScalarVariable name="c_xbeta_front" valueReference="45" causality="parameter" variability="tunable" initial="exact" description="Combined-slip loss function shape factor g_x(kappa,beta), front tire">
      <Real unit="1" start="1.1231"/>
    </ScalarVariable>
    <!-- 47 --><ScalarVariable name="r_bx1_front" valueReference="46" causality="parameter" variability="tunable" initial="exact" description="Combined-slip loss function coefficient r_bx1, front tire">
      <Real unit="1" start="13.476"/>
    </ScalarVariable>
    <!-- 48 --><ScalarVariable name="r_bx2_front" valueReference="47" causality="parameter" variability="tunable" initial="exact" description="Combined-slip loss function coefficient r_bx2, front tire">
      <Real unit="1" start="11.354"/>
    </ScalarVariable>
    <!-- 49 --><ScalarVariable name="d_y_front" valueReference="48" causality="parameter" variability="tunable" initial="exact" description="Pure lateral peak factor, front tire">
      <Real unit="1" start="1.3"/>
    </ScalarVariable>
    <!-- 50 --><ScalarVariable name="c_y_front" valueReference="49" causality="parameter" variability="tunable" initial="exact" description="Pure lateral shape factor, front tire">
      <Real unit="1" start="0.833"/>
    </ScalarVariable>
    <!-- 51 --><ScalarVariable name="b_y_front" valueReference="50" causality="parameter" variability="tunable" initial="exact" description="Pure lateral stiffness factor, front tire">
      <Real unit="1" start="15.418"/>
    </ScalarVariable>
    <!-- 52 --><ScalarVariable name="e_y_front" valueReference="51" causality="parameter" variability="tunable" initial="exact" description="Pure lateral curvature factor, front tire">
      <Real unit="1" start="-1.256"/>
    </ScalarVariable>
    <!-- 53 --><ScalarVariable name="c_ykappa_front" valueReference="52" causality="parameter" variability="tunable" initial="exact" description="Combined-slip loss function shape factor g_y(kappa,beta), front tire">
      <Real unit="1" start="1.0533"/>
    </ScalarVariable>
    <!-- 54 --><ScalarVariable name="r_by1_front" valueReference="53" causality="parameter" variability="tunable" initial="exact" description="Combined-slip loss function coefficient r_by1, front tire">
      <Real unit="1" start="7.7856"/>
    </ScalarVariable>
    <!-- 55 --><ScalarVariable name="r_by2_front" valueReference="54" causality="parameter" variability="tunable" initial="exact" description="Combined-slip loss function coefficient r_by2, front tire">
      <Real unit="1" start="8.1697"/>
    </ScalarVariable>
    <!-- 56 --><ScalarVariable name="d_x_rear" valueReference="55" causality="parameter" variability="tunable" initial="exact" description="Pure longitudinal Magic Formula peak factor, rear tire">
      <Real unit="1" start="1.355"/>
    </ScalarVariable>
    <!-- 57 --><ScalarVariable name="c_x_rear" valueReference="56" causality="parameter" variability="tunable" initial="exact" description="Pure longitudinal shape factor, rear tire">
      <Real unit="1" start="1.61"/>
    </ScalarVariable>
    <!-- 58 --><ScalarVariable name="b_x_rear" valueReference="57" causality="parameter" variability="tunable" initial="exact" description="Pure longitudinal stiffness factor, rear tire">
      <Real unit="1" start="11.919"/>
    </ScalarVariable>
    <!-- 59 --><ScalarVariable name="e_x_rear" valueReference="58" causality="parameter" variability="tunable" initial="exact" description="Pure longitudinal curvature factor, rear tire">
      <Real unit="1" start="0.0263"/>
    </ScalarVariable>
    <!-- 60 --><ScalarVariable name="c_xbeta_rear" valueReference="59" causality="parameter" variability="tunable" initial="exact" description="Combined-slip loss function shape factor g_x(kappa,beta), rear tire">
      <Real unit="1" start="1.1231"/>
    </ScalarVariable>
    <!-- 61 --><ScalarVariable name="r_bx1_rear" valueReference="60" causality="parameter" variability="tunable" initial="exact" description="Combined-slip loss function coefficient r_bx1, rear tire">
      <Real unit="1" start="13.476"/>
    </ScalarVariable>
    <!-- 62 --><ScalarVariable name="r_bx2_rear" valueReference="61" causality="parameter" variability="tunable" initial="exact" description="Combined-slip loss function coefficient r_bx2, rear tire">
      <Real unit="1" start="11.354"/>
    </ScalarVariable>
    <!-- 63 --><ScalarVariable name="d_y_rear" valueReference="62" causality="parameter" variability="tunable" initial="exact" description="Pure lateral peak factor, rear tire">
      <Real unit="1" start="1.3"/>
    </ScalarVariable>
    <!-- 64 --><ScalarVariable name="c_y_rear" valueReference="63" causality="parameter" variability="tunable" initial="exact" description="Pure lateral shape factor, rear tire">
      <Real unit="1" start="0.9"/>
    </ScalarVariable>
    <!-- 65 --><ScalarVariable name="b_y_rear" valueReference="64" causality="parameter" variability="tunable" initial="exact" description="Pure lateral stiffness factor, rear tire">
      <Real unit="1" start="11.478"/>
    </ScalarVariable>
    <!-- 66 --><ScalarVariable name="e_y_rear" valueReference="65" causality="parameter" variability="tunable" initial="exact" description="Pure lateral curvature factor, rear tire">
      <Real unit="1" start="-2.223"/>
    </ScalarVariable>
    <!-- 67 --><ScalarVariable name="c_ykappa_rear" valueReference="66" causality="parameter" variability="tunable" initial="exact" description="Combined-slip loss function shape factor g_y(kappa,beta), rear tire">
      <Real unit="1" start="1.0533"/>
    </ScalarVariable>
    <!-- 68 --><ScalarVariable name="r_by1_rear" valueReference="67" causality="parameter" variability="tunable" initial="exact" description="Combined-slip loss function coefficient r_by1, rear tire">
      <Real unit="1" start="7.7856"/>
    </ScalarVariable>
    <!-- 69 --><ScalarVariable name="r_by2_rear" valueReference="68" causality="parameter" variability="tunable" initial="exact" description="Combined-slip loss function coefficient r_by2, rear tire">
      <Real unit="1" start="8.1697"/>
    </ScalarVariable>
    <!-- 70 --><ScalarVariable name="v_min" valueReference="69" causality="parameter" variability="tunable" initial="exact" description="Minimum longitudinal contact-point speed: below it the slips are undefined and evaluation fails with fmi2Error">
      <Real unit="m/s" min="1e-6" start="1.0"/>
    </ScalarVariable>
    <!-- 71 --><ScalarVariable name="det_tolerance" valueReference="70" causality="parameter" variability="tunable" initial="exact" description="Smallest admissible (a+b+h(mu_fx-mu_rx))/(a+b), Theorem 2.5: below it the extended mass matrix counts as singular">
      <Real unit="1" min="0" start="1e-3"/>
    </ScalarVariable>
    <!-- 72 --><ScalarVariable name="cs_rel_tol" valueReference="71" causality="parameter" variability="tunable" initial="exact" description="Relative tolerance of the Co-Simulation internal integrator (Dormand-Prince 5(4), adaptive)">
      <Real unit="1" min="1e-14" max="1e-2" start="1e-9"/>
    </ScalarVariable>
    <!-- 73 --><ScalarVariable name="cs_max_step" valueReference="72" causality="parameter" variability="tunable" initial="exact" description="Largest internal step of the Co-Simulation integrator">
      <Real unit="s" min="1e-9" start="0.01"/>
    </ScalarVariable>
    <!-- 74 --><ScalarVariable name="variant" valueReference="73" causality="parameter" variability="fixed" initial="exact" description="Model variant: 1 LT-CAR, 2 LT2-CAR (linear tires), 3 bicycle without load transfer">
      <Enumeration declaredType="ModelVariant" min="1" max="3" start="1"/>
    </ScalarVariable>
    <!-- 75 --><ScalarVariable name="loss_function_form" valueReference="74" causality="parameter" variability="fixed" initial="exact" description="Combined-slip loss functions: 1 standard Magic Formula (square root), 2 as printed in the paper">
      <Enumeration declaredType="LossFunctionForm" min="1" max="2" start="1"/>
    </ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
      <Unknown index="1"/>
      <Unknown index="2"/>
      <Unknown index="3"/>
      <Unknown index="4"/>
      <Unknown index="5"/>
      <Unknown index="6"/>
      <Unknown index="16"/>
      <Unknown index="17"/>
      <Unknown index="18"/>
      <Unknown index="19"/>
      <Unknown index="20"/>
      <Unknown index="21"/>
      <Unknown index="22"/>
      <Unknown index="23"/>
      <Unknown index="24"/>
      <Unknown index="25"/>
      <Unknown index="26"/>
      <Unknown index="27"/>
      <Unknown index="28"/>
      <Unknown index="29"/>
      <Unknown index="30"/>
      <Unknown index="31"/>
      <Unknown index="32"/>
      <Unknown index="33"/>
      <Unknown index="34"/>
    </Outputs>
    <Derivatives>
      <Unknown index="7"/>
      <Unknown index="8"/>
      <Unknown index="9"/>
      <Unknown index="10"/>
      <Unknown index="11"/>
      <Unknown index="12"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="7"/>
      <Unknown index="8"/>
      <Unknown index="9"/>
      <Unknown index="10"/>
      <Unknown index="11"/>
      <Unknown index="12"/>
      <Unknown index="16"/>
      <Unknown index="17"/>
      <Unknown index="18"/>
      <Unknown index="19"/>
      <Unknown index="20"/>
      <Unknown index="21"/>
      <Unknown index="22"/>
      <Unknown index="23"/>
      <Unknown index="24"/>
      <Unknown index="25"/>
      <Unknown index="26"/>
      <Unknown index="27"/>
      <Unknown index="28"/>
      <Unknown index="29"/>
      <Unknown index="30"/>
      <Unknown index="31"/>
      <Unknown index="32"/>
      <Unknown index="33"/>
      <Unknown index="34"/>
    </InitialUnknowns>
  </ModelStructure>

</fmiModelDescription>
