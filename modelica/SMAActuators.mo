package SMAActuators "Joint actuators of the SMA-driven biped (Tarkesh Esfahani and Elahinia), SI units"

  partial model JointActuator "Interface shared by every joint actuator: swap one for another"
    input Real theta_ref(unit = "rad") "reference joint angle from the walking pattern";
    input Real theta(unit = "rad") "measured joint angle from the plant";
    input Real omega(unit = "rad/s") "measured joint angular velocity from the plant";
    output Real tau(unit = "N.m") "torque applied on the joint";
  end JointActuator;

  partial model WireMaterial "The SMA wire's diameter and thermal data, declared once for every model that needs them"
    parameter Real d(unit = "m") = 100e-6 "wire diameter d";
    parameter Real rho(unit = "kg/m3") = 6500 "density (paper appendix)";
    parameter Real c_p(unit = "J/(kg.K)") = 837.36 "specific heat, 0.2 kcal/(kg.C) (paper appendix)";
    parameter Real h_c(unit = "W/(m2.K)") = 150 "convection coefficient (paper appendix)";
  end WireMaterial;

  partial model Eq17TimeConstant "Eq 17: the wire's lumped thermal time constant, tau = rho c_p d / (4 h_c)"
    extends WireMaterial;
    final parameter Real time_constant(unit = "s") = rho * c_p * d / (4 * h_c) "Eq 17";
  end Eq17TimeConstant;

  partial model SMAWire "Eq 13-16: one bundle of n SMA wires, Joule heated, cooled by convection"
    extends WireMaterial;
    parameter Real n = 1 "number of wires n, pulling in parallel";
    parameter Real l0(unit = "m") = 0.1 "wire length l0";
    parameter Real r_p(unit = "m") = 0.005 "pulley radius r_p";
    parameter Real theta0(unit = "rad") = 0 "joint angle at which the wire has its prestrain";
    parameter Real epsilon_l = 0.04 "prestrain (Eq 14), within the 8 % maximum strain";
    parameter Real T_inf(unit = "K") = 293.15 "ambient temperature, 20 C (paper appendix)";
    parameter Real resistivity_M(unit = "Ohm.m") = 80e-8 "martensite (Flexinol)";
    parameter Real resistivity_A(unit = "Ohm.m") = 100e-8 "austenite (Flexinol)";
    parameter Real A_s(unit = "K") = 341.15 "austenite start, 68 C (Flexinol LT)";
    parameter Real A_f(unit = "K") = 351.15 "austenite finish, 78 C";
    parameter Real M_s(unit = "K") = 325.15 "martensite start, 52 C";
    parameter Real M_f(unit = "K") = 315.15 "martensite finish, 42 C";
    parameter Real D(unit = "Pa") = 28e9 "elastic modulus (Eq 15), martensite (Flexinol)";
    parameter Real Theta(unit = "Pa/K") = 0.55e6 "thermoelastic tensor (Eq 15), Liang and Rogers";
    parameter Real Omega(unit = "Pa") = -1.12e9 "transformation tensor (Eq 15): -D times 4 % recoverable strain";
    parameter Real sigma0(unit = "Pa") = 0 "stress in the reference state";
    parameter Real xi0 = 1 "martensite fraction in the reference state";
    parameter Real T0(unit = "K") = 293.15 "temperature of the reference state";
    parameter Real k_xi(unit = "1/s") = 200 "rate that keeps xi on its hysteresis branch (drift correction)";
    parameter Real xi_band = 1e-6 "tolerance within which xi counts as being on a branch";
    Real T(unit = "K", start = 293.15, fixed = true) "wire temperature";
    Real xi(start = 1, fixed = true) "martensite fraction";
    Real V(unit = "V") "voltage across each wire";
    Real epsilon "wire strain (Eq 14)";
    Real sigma(unit = "Pa") "wire stress (Eq 15)";
    Real current(unit = "A") "total current of the n wires";
    Real R(unit = "Ohm") "resistance of one wire";
    Real T_rate(unit = "K/s") "dT/dt";
    Real xi_heating "martensite fraction on the heating branch (A_s..A_f)";
    Real xi_cooling "martensite fraction on the cooling branch (M_f..M_s)";
    Real dxi_heating(unit = "1/K");
    Real dxi_cooling(unit = "1/K");
    Real tau_w(unit = "N.m") "wire torque on the pulley (Eq 13)";
  equation
    R = (xi * resistivity_M + (1 - xi) * resistivity_A) * l0 / (0.25 * 3.141592653589793 * d ^ 2);
    current = n * V / R;
    // Eq 16: m c_p dT/dt = V^2/R - h_c A_c (T - T_inf), m and A_c of one wire; dividing by m c_p
    // gives dT/dt = 4 V^2/(R rho c_p pi d^2 l0) - 4 h_c (T - T_inf)/(rho c_p d), whose time
    // constant is Eq 17, tau = rho c_p d / (4 h_c).
    T_rate = (V ^ 2 / R - h_c * 3.141592653589793 * d * l0 * (T - T_inf)) / (rho * 0.25 * 3.141592653589793 * d ^ 2 * l0 * c_p);
    der(T) = T_rate;
    // Liang-Rogers cosine kinetics of the major loop, in rate form
    xi_heating = if T <= A_s then 1.0 else if T >= A_f then 0.0 else 0.5 * (cos(3.141592653589793 * (T - A_s) / (A_f - A_s)) + 1);
    xi_cooling = if T <= M_f then 1.0 else if T >= M_s then 0.0 else 0.5 * (cos(3.141592653589793 * (T - M_f) / (M_s - M_f)) + 1);
    dxi_heating = if T <= A_s or T >= A_f then 0.0 else -0.5 * 3.141592653589793 / (A_f - A_s) * sin(3.141592653589793 * (T - A_s) / (A_f - A_s));
    dxi_cooling = if T <= M_f or T >= M_s then 0.0 else -0.5 * 3.141592653589793 / (M_s - M_f) * sin(3.141592653589793 * (T - M_f) / (M_s - M_f));
    // On a branch, xi follows it (dxi/dT times dT/dt); inside the loop it keeps its value; off the
    // loop it relaxes back onto it at k_xi.  "On a branch" has a band of xi_band, so that the
    // round-off of an integrator cannot make xi chatter across the switch of this rate.
    der(xi) = (if T_rate > 0 and xi >= xi_heating - xi_band then dxi_heating * T_rate
      else if T_rate < 0 and xi <= xi_cooling + xi_band then dxi_cooling * T_rate else 0.0)
      + k_xi * ((if xi > xi_heating then xi_heating else if xi < xi_cooling then xi_cooling else xi) - xi);
    // Eq 15, integrated from the reference state
    sigma = sigma0 + D * (epsilon - epsilon_l) + Omega * (xi - xi0) + Theta * (T - T0);
    // Eq 13: n wires of section pi d^2/4 pulling on the pulley
    tau_w = 0.25 * 3.141592653589793 * n * d ^ 2 * (if sigma > 0 then sigma else 0.0) * r_p;
  end SMAWire;

  partial model SMADrive "SMA wire on a pulley against a bias spring, with its drive electronics"
    // The model that extends this one declares theta_ref and theta (as inputs, or theta as a
    // state); inherited equations are instantiated in that model, where both names resolve.
    extends SMAWire;
    parameter Real k_s(unit = "N.m/rad") = 0.05 "bias spring stiffness";
    parameter Real tau_s0(unit = "N.m") = 0.0 "bias spring preload torque";
    parameter Real V_max(unit = "V") = 18 "drive voltage limit (Eq 19)";
    parameter Real K_p(unit = "V/rad") = 200 "proportional gain";
    parameter Real K_i(unit = "V/(rad.s)") = 400 "integral gain";
    parameter Real V_hold(unit = "V") = 0 "feed-forward voltage that holds the wire at its working temperature";
    Real e_int(unit = "rad.s", start = 0, fixed = true) "integrated tracking error (conditionally integrated: no wind-up)";
    Real V_demand(unit = "V") "controller output before saturation";
    Real tau_s(unit = "N.m") "bias spring torque, opposing the wire";
  equation
    // Eq 14: contracting the wire turns the joint positively
    epsilon = -2 * r_p * (theta - theta0) / l0 + epsilon_l;
    // Drive: feed-forward plus PI on the angle error, saturated to 0..V_max (the wire can only
    // be heated; the bias spring returns the joint); the integrator stops while the output is
    // saturated in the error's direction.
    V_demand = V_hold + K_p * (theta_ref - theta) + K_i * e_int;
    V = if V_demand > V_max then V_max else if V_demand < 0 then 0.0 else V_demand;
    der(e_int) = if (V_demand >= V_max and theta_ref > theta) or (V_demand <= 0 and theta_ref < theta) then 0.0 else theta_ref - theta;
    tau_s = k_s * (theta - theta0) + tau_s0;
  end SMADrive;

  model SMAJointActuator "The paper's Fig 4: pulley, SMA wire, bias spring, with its drive electronics"
    extends JointActuator;
    extends SMADrive;
    output Real T_out(unit = "K") = T "wire temperature";
    output Real xi_out = xi "martensite fraction";
    output Real sigma_out(unit = "Pa") = sigma "wire stress (Eq 15)";
    output Real V_out(unit = "V") = V "drive voltage across each wire";
    output Real current_out(unit = "A") = current "total current of the n wires";
  equation
    tau = tau_w - tau_s;
  end SMAJointActuator;

  model SMAJointStandalone "The SMA joint actuator driving its own joint load (Eq 12)"
    extends SMADrive;
    parameter Real I_e(unit = "kg.m2") = 1e-4 "inertia about the joint";
    parameter Real c_r(unit = "N.m.s/rad") = 1e-3 "rotational damping";
    input Real theta_ref(unit = "rad") "reference joint angle";
    input Real tau_load(unit = "N.m") "torque the joint must carry (tau_g of Eq 12)";
    output Real theta(unit = "rad", start = 0, fixed = true) "joint angle";
    Real omega(unit = "rad/s", start = 0, fixed = true) "joint angular velocity";
    output Real tau_w_out(unit = "N.m") = tau_w "wire torque on the pulley (Eq 13)";
    output Real T_out(unit = "K") = T "wire temperature";
    output Real xi_out = xi "martensite fraction";
    output Real sigma_out(unit = "Pa") = sigma "wire stress (Eq 15)";
    output Real V_out(unit = "V") = V "drive voltage across each wire";
  equation
    der(theta) = omega;
    // Eq 12: I_e theta'' + c_r theta' + tau_g + tau_s = tau_w
    der(omega) = (tau_w - c_r * omega - tau_load - tau_s) / I_e;
  end SMAJointStandalone;

  model FirstOrderLagJoint "The paper's simplification: the joint follows its reference with the lag of Eq 17"
    extends JointActuator;
    extends Eq17TimeConstant;
    parameter Real K_p(unit = "N.m/rad") = 1.0 "stiffness of the position loop that holds the lagged angle";
    parameter Real K_d(unit = "N.m.s/rad") = 0.05 "damping of that loop";
    Real theta_lag(unit = "rad", start = 0, fixed = true) "reference after the actuator's lag";
  equation
    der(theta_lag) = (theta_ref - theta_lag) / time_constant;
    tau = K_p * (theta_lag - theta) - K_d * omega;
  end FirstOrderLagJoint;

  model FirstOrderLagStandalone "The paper's simplification on its own: the joint angle lags its reference (Eq 17)"
    extends Eq17TimeConstant;
    input Real theta_ref(unit = "rad") "reference joint angle";
    input Real tau_load(unit = "N.m") "load torque (the lag model does not depend on it)";
    output Real theta(unit = "rad", start = 0, fixed = true) "joint angle";
  equation
    der(theta) = (theta_ref - theta) / time_constant;
  end FirstOrderLagStandalone;

  model TransportDelayJoint "The paper's own actuator model: the joint follows its reference after a pure delay of Eq 17's time"
    extends JointActuator;
    extends Eq17TimeConstant;
    parameter Real K_p(unit = "N.m/rad") = 1.0 "stiffness of the position loop that holds the delayed angle";
    parameter Real K_d(unit = "N.m.s/rad") = 0.05 "damping of that loop";
    output Real theta_delayed(unit = "rad") = delay(theta_ref, time_constant) "the reference a delay time ago";
  equation
    tau = K_p * (theta_delayed - theta) - K_d * omega;
  end TransportDelayJoint;

  model TransportDelayStandalone "The paper's own actuator model on its own: the joint angle is its reference a delay time ago (Eq 17)"
    extends Eq17TimeConstant;
    input Real theta_ref(unit = "rad") "reference joint angle";
    input Real tau_load(unit = "N.m") "load torque (the delay model does not depend on it)";
    output Real theta(unit = "rad") = delay(theta_ref, time_constant) "joint angle";
  end TransportDelayStandalone;

  model DCMotorJoint "A DC-motor joint: torque source with a PD position loop and a torque limit"
    extends JointActuator;
    parameter Real K_p(unit = "N.m/rad") = 5.0 "position gain";
    parameter Real K_d(unit = "N.m.s/rad") = 0.1 "damping gain";
    parameter Real tau_max(unit = "N.m") = 1.0 "stall torque after the gearbox";
    Real tau_demand(unit = "N.m") "PD torque before the limit";
  equation
    tau_demand = K_p * (theta_ref - theta) - K_d * omega;
    tau = if tau_demand > tau_max then tau_max else if tau_demand < -tau_max then -tau_max else tau_demand;
  end DCMotorJoint;
  model DCMotorLeg "One FMU serving three joints (hip, knee, ankle of a leg) with names of its own: the mapping example"
    parameter Real K_p(unit = "N.m/rad") = 5.0 "position gain of each joint";
    parameter Real K_d(unit = "N.m.s/rad") = 0.1 "damping gain of each joint";
    parameter Real tau_max(unit = "N.m") = 1.0 "torque limit of each joint";
    input Real q_set_hip(unit = "rad") "hip reference";
    input Real q_hip(unit = "rad") "hip angle";
    input Real w_hip(unit = "rad/s") "hip rate";
    input Real q_set_knee(unit = "rad") "knee reference";
    input Real q_knee(unit = "rad") "knee angle";
    input Real w_knee(unit = "rad/s") "knee rate";
    input Real q_set_ankle(unit = "rad") "ankle reference";
    input Real q_ankle(unit = "rad") "ankle angle";
    input Real w_ankle(unit = "rad/s") "ankle rate";
    output Real torque_hip(unit = "N.m") "hip torque";
    output Real torque_knee(unit = "N.m") "knee torque";
    output Real torque_ankle(unit = "N.m") "ankle torque";
  equation
    torque_hip = min(max(K_p * (q_set_hip - q_hip) - K_d * w_hip, -tau_max), tau_max);
    torque_knee = min(max(K_p * (q_set_knee - q_knee) - K_d * w_knee, -tau_max), tau_max);
    torque_ankle = min(max(K_p * (q_set_ankle - q_ankle) - K_d * w_ankle, -tau_max), tau_max);
  end DCMotorLeg;
  annotation(Documentation(info = "<html><p>Actuator physics for the cosim walking-pattern filter.
  Every model is written as explicit ODEs (der(x) = ...) and explicit algebraic equations, with
  if-expressions and no when, noEvent, smooth or pre, so that pymoca can flatten it and CasADi can
  generate its C code. Units are SI throughout (m, s, K, V, A, Pa, N.m). Symbols follow the paper.</p>
  <p>Material data: the paper's appendix (h_c = 150 W/m2K, c_p = 0.2 kcal/kg.C = 837.36 J/kg.K,
  rho = 6.5 g/cm3, T_inf = 20 C) and the Dynalloy Flexinol technical data sheet (resistivity
  80 microohm.cm martensite, 100 microohm.cm austenite; LT alloy: A_s 68 C, A_f 78 C, M_s 52 C,
  M_f 42 C; rated stress 172 MPa; moduli 28 GPa martensite, 83 GPa austenite).</p></html>"));
end SMAActuators;
