package SMAActuators "Joint actuators of the SMA-driven biped (Tarkesh Esfahani and Elahinia), SI units"

  partial model JointActuator "Interface shared by every joint actuator: swap one for another"
    input Real theta_ref(unit = "rad") "reference joint angle from the walking pattern";
    input Real theta(unit = "rad") "measured joint angle from the plant";
    input Real omega(unit = "rad/s") "measured joint angular velocity from the plant";
    output Real tau(unit = "N.m") "torque applied on the joint";
  end JointActuator;

  partial model WireMaterial "The SMA wire's diameter and thermal data, declared once for every model that needs them"
    // A min of 1e-60 (Modelica.Constants.small, the Modelica Standard Library's bound for a strictly
    // positive parameter) on the quantities that divide the equations: FMI's bounds are inclusive,
    // and with min = 0 a diameter, length, density, specific heat, resistivity, Clausius-Clapeyron
    // slope, pulley radius or inertia of 0 passed every importer's check and gave NaN at the first
    // step; now cosim (and any importer that checks bounds) refuses it before the run, naming it.
    parameter Real d(unit = "m", min = 1e-60) = 100e-6 "wire diameter d";
    parameter Real rho(unit = "kg/m3", min = 1e-60) = 6500 "density (paper appendix)";
    parameter Real c_p(unit = "J/(kg.K)", min = 1e-60) = 837.36 "specific heat, 0.2 kcal/(kg.C) (paper appendix)";
    parameter Real h_c(unit = "W/(m2.K)", min = 0) = 150 "convection coefficient (paper appendix)";
  end WireMaterial;

  partial model Eq17TimeConstant "Eq 17: the wire's lumped thermal time constant, tau = rho c_p d / (4 h_c)"
    extends WireMaterial;
    final parameter Real time_constant(unit = "s", min = 0) = rho * c_p * d / (4 * h_c) "Eq 17";
  end Eq17TimeConstant;

  partial model SMAWire "Eq 13-16: one bundle of n SMA wires, Joule heated, cooled by convection, with stress-shifted hysteresis, minor loops and latent heat"
    extends WireMaterial;
    parameter Real n(min = 1) = 1 "number of wires n, pulling in parallel";
    parameter Real l0(unit = "m", min = 1e-60) = 0.1 "wire length l0";
    parameter Real r_p(unit = "m", min = 1e-60) = 0.005 "pulley radius r_p";
    parameter Real theta0(unit = "rad") = 0 "joint angle at which the wire has its prestrain";
    parameter Real epsilon_l(min = 0, max = 0.08) = 0.04 "prestrain (Eq 14), within the 8 % maximum strain";
    parameter Real T_inf(unit = "K", min = 0) = 293.15 "ambient temperature, 20 C (paper appendix)";
    parameter Real resistivity_M(unit = "Ohm.m", min = 1e-60) = 80e-8 "martensite (Flexinol)";
    parameter Real resistivity_A(unit = "Ohm.m", min = 1e-60) = 100e-8 "austenite (Flexinol)";
    parameter Real A_s(unit = "K", min = 0) = 341.15 "austenite start at zero stress, 68 C (Flexinol LT)";
    parameter Real A_f(unit = "K", min = 0) = 351.15 "austenite finish at zero stress, 78 C";
    parameter Real M_s(unit = "K", min = 0) = 325.15 "martensite start at zero stress, 52 C";
    parameter Real M_f(unit = "K", min = 0) = 315.15 "martensite finish at zero stress, 42 C";
    parameter Real C_A(unit = "Pa/K", min = 1e-60) = 13.8e6 "Clausius-Clapeyron slope of A_s and A_f: they rise by sigma/C_A (Liang and Rogers; Brinson)";
    parameter Real C_M(unit = "Pa/K", min = 1e-60) = 8e6 "Clausius-Clapeyron slope of M_s and M_f: they rise by sigma/C_M (Liang and Rogers; Brinson)";
    parameter Real D(unit = "Pa", min = 0) = 28e9 "elastic modulus (Eq 15), martensite (Flexinol)";
    parameter Real Theta(unit = "Pa/K") = 0.55e6 "thermoelastic tensor (Eq 15), Liang and Rogers";
    parameter Real Omega(unit = "Pa") = -1.12e9 "transformation tensor (Eq 15): -D times 4 % recoverable strain";
    parameter Real L(unit = "J/kg", min = 0) = 24.2e3 "latent heat of transformation, 5.78 cal/g (Flexinol); 0 gives Eq 16 as the paper writes it";
    parameter Real T_max(unit = "K", min = 0) = 393.15 "wire temperature limit, 120 C (the project's choice, 40 K above A_f): the drive never heats past it, the FMU warns if anything else does";
    parameter Real sigma0(unit = "Pa") = 0 "stress in the reference state";
    parameter Real xi0(min = 0, max = 1) = 1 "martensite fraction in the reference state";
    parameter Real T0(unit = "K", min = 0) = 293.15 "temperature of the reference state";
    parameter Real k_xi(unit = "1/s", min = 0) = 200 "rate that keeps xi inside the major loop (drift correction)";
    parameter Real xi_band(min = 0) = 1e-6 "tolerance within which xi counts as being on a major branch";
    Real T(unit = "K", start = 293.15, fixed = true, min = 0, max = T_max) "wire temperature";
    Real xi(start = 1, fixed = true, min = 0, max = 1) "martensite fraction";
    Real V(unit = "V") "voltage across each wire";
    Real epsilon "wire strain (Eq 14)";
    Real strain_rate(unit = "1/s") "d epsilon / dt (Eq 14)";
    Real sigma(unit = "Pa") "wire stress (Eq 15)";
    Real current(unit = "A") "total current of the n wires";
    Real R(unit = "Ohm") "resistance of one wire";
    Real T_rate(unit = "K/s") "dT/dt";
    Real heat_rate(unit = "K/s") "dT/dt of Eq 16 alone (Joule heat and convection, no latent heat)";
    Real stressed "1 while the wire is in tension, else 0 (a slack wire shifts nothing)";
    Real z_A(unit = "K") "temperature less the stress shift of the austenite temperatures, T - sigma/C_A";
    Real z_M(unit = "K") "temperature less the stress shift of the martensite temperatures, T - sigma/C_M";
    Real xi_heating "martensite fraction on the major heating branch (A_s..A_f, shifted)";
    Real xi_cooling "martensite fraction on the major cooling branch (M_f..M_s, shifted)";
    Real slope_heating(unit = "1/K") "d xi / d z_A on heating at this state";
    Real slope_cooling(unit = "1/K") "d xi / d z_M on cooling at this state";
    Real heating "1 while the wire transforms towards austenite";
    Real cooling "1 while the wire transforms towards martensite";
    Real slope(unit = "1/K") "d xi / dz of the transformation under way, 0 if none";
    Real beta "d z / dT at constant strain and xi: 1 - Theta/C while stressed";
    Real strain_drive(unit = "K/s") "the rate at which straining the wire shifts z: D (d epsilon/dt) / C while stressed";
    Real gain(unit = "1/K") "d xi / d(beta T - ...) once the stress that xi itself changes is included";
    Real tau_w(unit = "N.m") "wire torque on the pulley (Eq 13)";
  equation
    R = (xi * resistivity_M + (1 - xi) * resistivity_A) * l0 / (0.25 * 3.141592653589793 * d ^ 2);
    current = n * V / R;
    // Eq 16: m c_p dT/dt = V^2/R - h_c A_c (T - T_inf) + m L dxi/dt, m and A_c of one wire.  The
    // latent term is not in the paper's Eq 16: the forward transformation (xi rising) releases
    // L per kg, the reverse one absorbs it.  Dividing by m c_p, the first two terms have the
    // time constant of Eq 17, tau = rho c_p d / (4 h_c).
    heat_rate = (V ^ 2 / R - h_c * 3.141592653589793 * d * l0 * (T - T_inf)) / (rho * 0.25 * 3.141592653589793 * d ^ 2 * l0 * c_p);
    // Stress-dependent transformation temperatures (Liang and Rogers 1990; Brinson 1993): under a
    // tensile stress sigma every transformation temperature rises by sigma/C, so the kinetics are
    // those of the stress-free wire in z = T - sigma/C.
    stressed = if sigma > 0 then 1.0 else 0.0;
    z_A = T - stressed * sigma / C_A;
    z_M = T - stressed * sigma / C_M;
    // Liang-Rogers cosine kinetics of the major loop
    xi_heating = if z_A <= A_s then 1.0 else if z_A >= A_f then 0.0 else 0.5 * (cos((3.141592653589793 / (A_f - A_s)) * (z_A - A_s)) + 1);
    xi_cooling = if z_M <= M_f then 1.0 else if z_M >= M_s then 0.0 else 0.5 * (cos((3.141592653589793 / (M_s - M_f)) * (z_M - M_f)) + 1);
    // Minor loops, memoryless ("shifted branch"): on a major branch xi follows its slope; inside
    // the loop xi moves with the slope the major branch has at the same xi, -a sqrt(xi (1 - xi)),
    // so that a reversal inside the loop starts the major branch translated in temperature through
    // the reversal point (a differential, Duhem-type hysteresis model; see the documentation).
    slope_heating = if xi <= 0 then 0.0 else if xi >= xi_heating - xi_band then
        (if z_A <= A_s or z_A >= A_f then 0.0 else -0.5 * (3.141592653589793 / (A_f - A_s)) * sin((3.141592653589793 / (A_f - A_s)) * (z_A - A_s)))
      else -(3.141592653589793 / (A_f - A_s)) * sqrt(max(xi * (1 - xi), 1e-12));
    slope_cooling = if xi >= 1 then 0.0 else if xi <= xi_cooling + xi_band then
        (if z_M <= M_f or z_M >= M_s then 0.0 else -0.5 * (3.141592653589793 / (M_s - M_f)) * sin((3.141592653589793 / (M_s - M_f)) * (z_M - M_f)))
      else -(3.141592653589793 / (M_s - M_f)) * sqrt(max(xi * (1 - xi), 1e-12));
    // Which way the wire transforms: the sign of dz/dt with xi held (the stress feedback and the
    // latent heat below scale dz/dt by positive factors, so they cannot change its sign)
    heating = if (1 - stressed * Theta / C_A) * heat_rate - stressed * D * strain_rate / C_A > 0 then 1.0 else 0.0;
    cooling = if heating < 0.5 and (1 - stressed * Theta / C_M) * heat_rate - stressed * D * strain_rate / C_M < 0 then 1.0 else 0.0;
    slope = heating * slope_heating + cooling * slope_cooling;
    beta = if heating > 0.5 then (1 - stressed * Theta / C_A) else (1 - stressed * Theta / C_M);
    strain_drive = stressed * D * strain_rate / (if heating > 0.5 then C_A else C_M);
    // The stress-xi coupling, solved in closed form: with dxi/dt = slope dz/dt, dz/dt = dT/dt -
    // (D de/dt + Omega dxi/dt + Theta dT/dt)/C (Eq 15 differentiated), so dxi/dt = gain (beta
    // dT/dt - strain_drive) with gain = slope / (1 + Omega slope / C); both Omega and slope are
    // negative, so the denominator is at least 1 (the transformation's own stress slows it).
    gain = slope / (1 + stressed * Omega * slope / (if heating > 0.5 then C_A else C_M));
    // The latent heat, solved with it: dT/dt = heat_rate + (L/c_p) dxi/dt
    T_rate = (heat_rate - L / c_p * gain * strain_drive) / (1 - L / c_p * gain * beta);
    der(T) = T_rate;
    // off the major loop (round-off, or a start value outside it) xi relaxes back onto it at k_xi
    der(xi) = gain * (beta * T_rate - strain_drive)
      + k_xi * ((if xi > xi_heating then xi_heating else if xi < xi_cooling then xi_cooling else xi) - xi);
    // Eq 15, integrated from the reference state
    sigma = sigma0 + D * (epsilon - epsilon_l) + Omega * (xi - xi0) + Theta * (T - T0);
    // Eq 13: n wires of section 3.141592653589793 d^2/4 pulling on the pulley
    tau_w = 0.25 * 3.141592653589793 * n * d ^ 2 * (if sigma > 0 then sigma else 0.0) * r_p;
  end SMAWire;

  partial model WireDrive "The drive's inversion of one wire's model: the voltage that brings the wire to a target strain under the stress it must carry, in tau_lead"
    // The model that extends this one (or instantiates DrivenWire) gives epsilon, strain_rate,
    // epsilon_target, sigma_need and enable.
    extends SMAWire;
    parameter Real V_max(unit = "V", min = 0) = 4 "drive voltage limit (Eq 19 with overdrive)";
    parameter Real tau_lead(unit = "s", min = 0) = 0.2 "time in which the drive asks the wire to reach its target temperature";
    parameter Real T_guard(unit = "K", min = 0) = 5 "below T_max the drive's voltage limit falls linearly to zero over this band";
    parameter Real sigma_max(unit = "Pa", min = 0) = 172e6 "rated stress (Flexinol): the drive never aims the wire above it";
    parameter Real sigma_guard(unit = "Pa", min = 0) = 10e6 "below sigma_max the drive's voltage limit falls linearly to zero over this band: heating never adds to a load past the rated stress";
    Real epsilon_target "strain the drive aims the wire at";
    Real sigma_need(unit = "Pa") "stress the wire must carry at epsilon_target";
    Real enable "1 while the drive may heat the wire, 0 to leave it unpowered";
    Real xi_target "martensite fraction that puts the wire at epsilon_target under sigma_need (Eq 15 inverted)";
    Real T_target(unit = "K") "temperature on the branch through the present state where xi reaches xi_target";
    Real T_aim(unit = "K") "T_target within the temperature limit";
    Real power(unit = "W") "Joule power per wire that brings T to T_aim in tau_lead (Eq 16 inverted)";
    Real V_limit(unit = "V") "V_max, reduced to zero over T_guard below T_max and over sigma_guard below sigma_max";
    Real V_demand(unit = "V") "voltage before the limits";
  equation
    // Eq 15 solved for xi at the target's strain, the stress needed and the present temperature
    xi_target = min(max(xi0 + (sigma_need - sigma0 - D * (epsilon_target - epsilon_l) - Theta * (T - T0)) / Omega, 0), 1);
    // The temperature at which xi reaches xi_target on the branch through the present state
    // (the minor-loop form of SMAWire): the major branch if the wire is on it, else that branch
    // translated through (z, xi); plus the shift of the stress the wire will carry there.  (xi may sit a round-off below 0: the
    // target 0 then holds, it does not turn to cooling.  acos is taken 1e-12 inside its domain:
    // at +-1 its derivative is infinite, and the directional derivatives would be NaN.)
    T_target = if xi_target <= max(xi, 0) then
        (if xi >= xi_heating - xi_band then A_s else z_A - acos(min(max(2 * xi - 1, -1 + 1e-12), 1 - 1e-12)) / (3.141592653589793 / (A_f - A_s))) + acos(min(max(2 * xi_target - 1, -1 + 1e-12), 1 - 1e-12)) / (3.141592653589793 / (A_f - A_s)) + max(sigma_need, 0) / C_A
      else
        (if xi <= xi_cooling + xi_band then M_f else z_M - acos(min(max(2 * xi - 1, -1 + 1e-12), 1 - 1e-12)) / (3.141592653589793 / (M_s - M_f))) + acos(min(max(2 * xi_target - 1, -1 + 1e-12), 1 - 1e-12)) / (3.141592653589793 / (M_s - M_f)) + max(sigma_need, 0) / C_M;
    T_aim = min(T_target, T_max - T_guard);
    // Eq 16 inverted: the power that holds T_aim against convection, plus the power that closes
    // the gap T_aim - T in tau_lead, plus the latent heat of the transformation that takes
    // (absorbed on the way to austenite, released on the way back)
    power = h_c * 3.141592653589793 * d * l0 * (T_aim - T_inf)
      + rho * 0.25 * 3.141592653589793 * d ^ 2 * l0 * (c_p * (T_aim - T) + L * (xi - xi_target)) / tau_lead;
    V_demand = sqrt(max(power * R, 1e-12));
    // the temperature limit: no voltage at T_max, so Joule heat alone can never pass it; the stress
    // limit: no voltage at sigma_max, so a wire that the plant loads past its rated stress cools
    // and gives way instead of pulling harder (the load alone can still pass it)
    V_limit = V_max * min(max((T_max - T) / T_guard, 0), 1) * min(max((sigma_max - sigma) / sigma_guard, 0), 1);
    V = if enable < 0.5 or power <= 0 then 0.0 else min(V_demand, V_limit);
  end WireDrive;

  model DrivenWire "One SMA wire bundle with its drive, as a component (the antagonistic joints hold two)"
    extends WireDrive;
  end DrivenWire;

  partial model SMADrive "SMA wire on a pulley against a bias spring, with a drive that inverts the wire's model"
    // The model that extends this one declares theta_ref, theta and omega (as inputs, or theta
    // and omega as states); inherited equations are instantiated in that model, where the names
    // resolve.
    extends WireDrive;
    parameter Real k_s(unit = "N.m/rad", min = 0) = 0.01 "bias spring stiffness (the default wire reaches about 100 MPa over its stroke)";
    parameter Real tau_s0(unit = "N.m") = 0.002 "bias spring preload torque (about 50 MPa on the default wire: it stays taut)";
    parameter Real K_p(min = 0) = 0.5 "angle error added to the drive's target angle, per rad of error (0.5 and K_i 0.2 let the paper's robot stand in lockstep; 1 and 0.5 made it hunt and fall)";
    parameter Real K_i(unit = "1/s", min = 0) = 0.2 "integral of the angle error added to the target angle";
    parameter Real sigma_taut(unit = "Pa", min = 0) = 20e6 "least stress the drive keeps in the wire: a slack wire leaves the joint to the bias spring alone";
    parameter Real preview_time(unit = "s", min = 0) = 0.2 "how far ahead theta_ref_ahead looks (the master supplies it)";
    input Real theta_ref_ahead(unit = "rad") "reference joint angle preview_time ahead (theta_ref if no preview)";
    input Real tau_ref_ahead(unit = "N.m") "joint torque the pattern needs preview_time ahead (0 if not known)";
    Real e_int(unit = "rad.s", start = 0, fixed = true) "integrated tracking error (conditionally integrated: no wind-up)";
    Real theta_target(unit = "rad") "angle the drive aims the wire at: the preview plus the error feedback";
    Real tau_s(unit = "N.m") "bias spring torque, opposing the wire";
  equation
    // Eq 14: contracting the wire turns the joint positively
    epsilon = -2 * r_p * (theta - theta0) / l0 + epsilon_l;
    strain_rate = -2 * r_p * omega / l0;
    // The drive (not in the paper; see the documentation).  Target angle: the reference a preview
    // time ahead (the pattern is known in advance; the wire needs time to heat or cool) plus PI
    // feedback on the present error.
    theta_target = theta_ref_ahead + K_p * (theta_ref - theta) + K_i * e_int;
    epsilon_target = -2 * r_p * (theta_target - theta0) / l0 + epsilon_l;
    enable = 1;
    // The stress the wire must carry at the target: the present stress (the plant's load acting
    // through the joint), but at least what balances the bias spring and the torque the pattern
    // needs there (a slack wire, or a joint held by a fixture, tells nothing of the load), and at
    // least sigma_taut (a taut wire makes the joint about 40 times stiffer than the spring alone),
    // at most sigma_max (the rated stress: the drive never asks the wire for more)
    sigma_need = min(max(max(sigma, (k_s * (theta_target - theta0) + tau_s0 + tau_ref_ahead) / (0.25 * 3.141592653589793 * n * d ^ 2 * r_p)), sigma_taut), sigma_max);
    der(e_int) = if (V >= V_limit and theta_ref > theta) or (V <= 0 and theta_ref < theta) then 0.0 else theta_ref - theta;
    tau_s = k_s * (theta - theta0) + tau_s0;
  end SMADrive;

  model SMAJointActuator "The paper's Fig 4: pulley, SMA wire, bias spring, with its drive electronics"
    extends JointActuator;
    extends SMADrive;
    output Real T_out(unit = "K", min = 0) = T "wire temperature";
    output Real xi_out(min = 0, max = 1) = xi "martensite fraction";
    output Real sigma_out(unit = "Pa") = sigma "wire stress (Eq 15)";
    output Real V_out(unit = "V", min = 0) = V "drive voltage across each wire";
    output Real current_out(unit = "A", min = 0) = current "total current of the n wires";
    output Real power_out(unit = "W", min = 0) = V * current "electrical power the drive delivers to the n wires";
  equation
    tau = tau_w - tau_s;
  end SMAJointActuator;

  model SMAJointStandalone "The SMA joint actuator driving its own joint load (Eq 12)"
    extends SMADrive;
    parameter Real I_e(unit = "kg.m2", min = 1e-60) = 1e-4 "inertia about the joint";
    parameter Real c_r(unit = "N.m.s/rad", min = 0) = 1e-3 "rotational damping";
    input Real theta_ref(unit = "rad") "reference joint angle";
    input Real tau_load(unit = "N.m") "torque the joint must carry (tau_g of Eq 12)";
    output Real theta(unit = "rad", start = 0, fixed = true) "joint angle";
    Real omega(unit = "rad/s", start = 0, fixed = true) "joint angular velocity";
    output Real tau_w_out(unit = "N.m") = tau_w "wire torque on the pulley (Eq 13)";
    output Real T_out(unit = "K", min = 0) = T "wire temperature";
    output Real xi_out(min = 0, max = 1) = xi "martensite fraction";
    output Real sigma_out(unit = "Pa") = sigma "wire stress (Eq 15)";
    output Real V_out(unit = "V", min = 0) = V "drive voltage across each wire";
    output Real current_out(unit = "A", min = 0) = current "total current of the n wires";
    output Real power_out(unit = "W", min = 0) = V * current "electrical power the drive delivers to the n wires";
  equation
    der(theta) = omega;
    // Eq 12: I_e theta'' + c_r theta' + tau_g + tau_s = tau_w
    der(omega) = (tau_w - c_r * omega - tau_load - tau_s) / I_e;
  end SMAJointStandalone;

  partial model SelfLockingWormDrive "An antagonistic pair of SMA wires turning a self-locking worm that drives the joint's gear, with the pair's drive"
    // The model that extends this one declares theta_ref and theta and gives tau_g, the load
    // torque on the gear.  Two wires, wire_a and wire_b, pull on the worm's drum of radius r_p:
    // contracting wire_a turns the joint positively, wire_b negatively.  The worm is massless
    // and quasi-static: it moves only when the wires' net torque beats the thread's friction
    // (Coulomb, proportional to the load), and a self-locking worm (friction angle above its
    // lead angle) cannot be turned by the load at all, so the joint holds with both wires cold.
    parameter Real N(min = 1) = 30 "worm ratio: turns of the worm (and its drum) per turn of the joint";
    parameter Real lead_angle(unit = "rad", min = 1e-60, max = 1.5) = 0.0873 "lead angle of the worm, 5 deg (single-start worms: 3-10 deg)";
    parameter Real mu(min = 0) = 0.1 "friction coefficient of the worm's thread on the gear (steel on bronze, lubricated, at low sliding speed: 0.05-0.15)";
    parameter Real K_t(unit = "N.m/rad", min = 1e-60) = 30 "stiffness of the series spring between the gear and the joint (a series elastic actuator: the joint's torque is K_t times its deflection); scenarios/sma_walker.yaml softens its ankles' to 15 (docs/results/sma_joints.md)";
    parameter Real c_t(unit = "N.m.s/rad", min = 0) = 0.05 "damping across that spring";
    parameter Real t_slip(unit = "s", min = 1e-60) = 0.002 "time in which a wire's excess over the worm's breakaway torque relaxes as the worm slips (the stick-slip's regularisation: the results converge as it falls, see the documentation)";
    parameter Real theta0(unit = "rad") = 0 "joint angle at the centre of the stroke, where both wires are at epsilon_c";
    parameter Real epsilon_c(min = 0, max = 0.08) = 0.023 "each wire's strain at the centre of the stroke: halfway between its prestrain and the strain that still carries sigma_max";
    parameter Real phi0(unit = "rad") = 0 "gear angle at the start (the sizing sets the pattern's first joint angle)";
    parameter Real K_p(min = 0) = 0 "joint angle error added to the gear's target, per rad of error (0: the target is the previewed reference and its deflection; 0.5 made the biped's ankles hunt)";
    parameter Real band(unit = "rad", min = 0) = 0.002 "gear angle error within which neither wire pulls: the worm holds the joint";
    parameter Real sigma_idle(unit = "Pa", min = 0) = 0 "stress the drive keeps in a wire that does not pull, so that it pulls at once when asked (0: it rests unpowered and goes slack, and the worm holds the joint with no power at all; 10 and 30 MPa tracked worse, the taut wire resisting the one that pulls)";
    parameter Real preview_time(unit = "s", min = 0) = 0.2 "how far ahead theta_ref_ahead looks (the master supplies it)";
    input Real theta_ref_ahead(unit = "rad") "reference joint angle preview_time ahead (theta_ref if no preview)";
    input Real tau_ref_ahead(unit = "N.m") "joint torque the pattern needs preview_time ahead (0 if not known)";
    DrivenWire wire_a "contracting it turns the joint positively";
    DrivenWire wire_b "contracting it turns the joint negatively";
    final parameter Real eta_forward(unit = "1") = tan(lead_angle) / tan(lead_angle + atan(mu)) "worm driving the gear: efficiency tan(lambda) / tan(lambda + rho), rho = atan(mu)";
    final parameter Real eta_back(unit = "1") = tan(lead_angle - atan(mu)) / tan(lead_angle) "gear driving the worm: tan(lambda - rho) / tan(lambda), negative for a self-locking worm";
    final parameter Real phi_range(unit = "rad") = min(wire_a.epsilon_l - epsilon_c, epsilon_c - wire_a.sigma_max / wire_a.D) * wire_a.l0 / (2 * wire_a.r_p * N) "half the joint's stroke: each wire between its prestrain and the strain that carries sigma_max";
    final parameter Real b_slip(unit = "N.m.s/rad") = t_slip * 0.5 * 3.141592653589793 * (wire_a.n * wire_a.d ^ 2 * wire_a.D * wire_a.r_p ^ 2 / wire_a.l0 + wire_b.n * wire_b.d ^ 2 * wire_b.D * wire_b.r_p ^ 2 / wire_b.l0) "the worm's viscous slip coefficient: t_slip times the two wires' elastic stiffness on the drum";
    Real dphi(unit = "rad", start = 0, fixed = true) "gear angle less phi0";
    Real phi(unit = "rad") "gear angle";
    Real phi_rate(unit = "rad/s") "gear angular velocity";
    Real tau_g(unit = "N.m") "load torque on the gear (positive resists a positive turn)";
    Real tau_in(unit = "N.m") "the wires' net torque on the worm";
    Real tau_forward(unit = "N.m") "worm torque that turns the gear positively against tau_g";
    Real tau_backward(unit = "N.m") "worm torque that turns the gear negatively against tau_g";
    Real forward_ahead(unit = "N.m") "tau_forward at the previewed load";
    Real backward_ahead(unit = "N.m") "tau_backward at the previewed load";
    Real phi_target(unit = "rad") "gear angle the drive aims at: the preview, its deflection under the previewed load, the error feedback";
    Real phi_error(unit = "rad") "phi_target - phi";
  equation
    phi = phi0 + dphi;
    // Eq 14 for each wire on the worm's drum, which turns N times the gear
    wire_a.epsilon = epsilon_c - 2 * wire_a.r_p * N * (phi - theta0) / wire_a.l0;
    wire_b.epsilon = epsilon_c + 2 * wire_b.r_p * N * (phi - theta0) / wire_b.l0;
    wire_a.strain_rate = -2 * wire_a.r_p * N * phi_rate / wire_a.l0;
    wire_b.strain_rate = 2 * wire_b.r_p * N * phi_rate / wire_b.l0;
    tau_in = wire_a.tau_w - wire_b.tau_w;
    // The worm's thread (a power screw: Shigley's Mechanical Engineering Design, worm gearing):
    // the worm torque that moves the gear against a resisting load tau_g is tau_g / (N eta_forward);
    // with an assisting load it is tau_g eta_back / N, of the other sign when self-locking.
    tau_forward = tau_g / N * (if tau_g > 0 then 1 / eta_forward else eta_back);
    tau_backward = tau_g / N * (if tau_g > 0 then eta_back else 1 / eta_forward);
    // Stuck between the two; past one, the worm slips at the rate that relaxes the excess in t_slip
    phi_rate = (if tau_in > tau_forward then tau_in - tau_forward else if tau_in < tau_backward then tau_in - tau_backward else 0.0) / (N * b_slip);
    der(dphi) = phi_rate;
    // The drive (the project's; see the documentation): aim the gear at the reference a preview
    // time ahead, deflected by the previewed torque through K_t, plus feedback on the joint's
    // error, within the stroke; heat the wire that pulls that way while the error is outside the
    // band, leave both unpowered inside it.
    phi_target = min(max(theta_ref_ahead + tau_ref_ahead / K_t + K_p * (theta_ref - theta), theta0 - phi_range), theta0 + phi_range);
    phi_error = phi_target - phi;
    wire_a.enable = if phi_error > band or sigma_idle > 0 then 1.0 else 0.0;
    wire_b.enable = if phi_error < -band or sigma_idle > 0 then 1.0 else 0.0;
    wire_a.epsilon_target = epsilon_c - 2 * wire_a.r_p * N * (phi_target - theta0) / wire_a.l0;
    wire_b.epsilon_target = epsilon_c + 2 * wire_b.r_p * N * (phi_target - theta0) / wire_b.l0;
    forward_ahead = tau_ref_ahead / N * (if tau_ref_ahead > 0 then 1 / eta_forward else eta_back);
    backward_ahead = tau_ref_ahead / N * (if tau_ref_ahead > 0 then eta_back else 1 / eta_forward);
    // the pulling wire: the stress that beats the worm's breakaway, now or at the previewed load,
    // and the other wire's pull, within the rated stress; the other one: sigma_idle.  (In this
    // single-fraction wire model a cold wire shorter than its prestrain is slack, and must
    // transform part of the way before it pulls again: sigma_idle keeps it just taut.)
    wire_a.sigma_need = if phi_error > band then min(max((max(max(tau_forward, forward_ahead), 0) + wire_b.tau_w) / (0.25 * 3.141592653589793 * wire_a.n * wire_a.d ^ 2 * wire_a.r_p), sigma_idle), wire_a.sigma_max) else sigma_idle;
    wire_b.sigma_need = if phi_error < -band then min(max((max(max(-tau_backward, -backward_ahead), 0) + wire_a.tau_w) / (0.25 * 3.141592653589793 * wire_b.n * wire_b.d ^ 2 * wire_b.r_p), sigma_idle), wire_b.sigma_max) else sigma_idle;
  end SelfLockingWormDrive;

  model SMAWormJoint "Antagonistic SMA wires on a self-locking worm gear: a joint the load cannot back-drive"
    extends JointActuator;
    extends SelfLockingWormDrive;
    output Real theta_gear(unit = "rad") = phi "gear angle";
    output Real T_a(unit = "K", min = 0) = wire_a.T "temperature of wire_a";
    output Real T_b(unit = "K", min = 0) = wire_b.T "temperature of wire_b";
    output Real sigma_a(unit = "Pa") = wire_a.sigma "stress of wire_a (Eq 15)";
    output Real sigma_b(unit = "Pa") = wire_b.sigma "stress of wire_b (Eq 15)";
    output Real V_a(unit = "V", min = 0) = wire_a.V "drive voltage across each wire of wire_a";
    output Real V_b(unit = "V", min = 0) = wire_b.V "drive voltage across each wire of wire_b";
    output Real current_out(unit = "A", min = 0) = wire_a.current + wire_b.current "total current of both bundles";
    output Real power_out(unit = "W", min = 0) = wire_a.V * wire_a.current + wire_b.V * wire_b.current "electrical power the drive delivers to both bundles";
  equation
    tau_g = K_t * (phi - theta);
    // the damper acts on the joint; its reaction on the gear is left out of the worm's load (at
    // most c_t |phi_rate - omega|, against K_t times the deflection)
    tau = tau_g + c_t * (phi_rate - omega);
  end SMAWormJoint;

  model SMAWormStandalone "The worm-gear SMA joint on its own: the joint angle under a given load torque"
    extends SelfLockingWormDrive;
    input Real theta_ref(unit = "rad") "reference joint angle";
    input Real tau_load(unit = "N.m") "torque the joint must carry (tau_g of Eq 12)";
    output Real theta(unit = "rad") "joint angle: the gear's, less the deflection of K_t under the load";
    output Real T_a(unit = "K", min = 0) = wire_a.T "temperature of wire_a";
    output Real T_b(unit = "K", min = 0) = wire_b.T "temperature of wire_b";
    output Real sigma_a(unit = "Pa") = wire_a.sigma "stress of wire_a (Eq 15)";
    output Real sigma_b(unit = "Pa") = wire_b.sigma "stress of wire_b (Eq 15)";
    output Real current_out(unit = "A", min = 0) = wire_a.current + wire_b.current "total current of both bundles";
    output Real power_out(unit = "W", min = 0) = wire_a.V * wire_a.current + wire_b.V * wire_b.current "electrical power the drive delivers to both bundles";
  equation
    // the joint's own mode through K_t (its inertia on the stiffness, hundreds of rad/s) is far
    // faster than the wires: quasi-static here
    tau_g = tau_load;
    theta = phi - tau_load / K_t;
  end SMAWormStandalone;

  model FirstOrderLagJoint "The paper's simplification: the joint follows its reference with the lag of Eq 17"
    extends JointActuator;
    extends Eq17TimeConstant;
    parameter Real K_p(unit = "N.m/rad", min = 0) = 1.0 "stiffness of the position loop that holds the lagged angle";
    parameter Real K_d(unit = "N.m.s/rad", min = 0) = 0.05 "damping of that loop";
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
    parameter Real K_p(unit = "N.m/rad", min = 0) = 1.0 "stiffness of the position loop that holds the delayed angle";
    parameter Real K_d(unit = "N.m.s/rad", min = 0) = 0.05 "damping of that loop";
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
    parameter Real K_p(unit = "N.m/rad", min = 0) = 5.0 "position gain";
    parameter Real K_d(unit = "N.m.s/rad", min = 0) = 0.1 "damping gain";
    parameter Real tau_max(unit = "N.m", min = 0) = 1.0 "stall torque after the gearbox";
    Real tau_demand(unit = "N.m") "PD torque before the limit";
  equation
    tau_demand = K_p * (theta_ref - theta) - K_d * omega;
    tau = if tau_demand > tau_max then tau_max else if tau_demand < -tau_max then -tau_max else tau_demand;
  end DCMotorJoint;
  model DCMotorLeg "One FMU serving three joints (hip, knee, ankle of a leg) with names of its own: the mapping example"
    parameter Real K_p(unit = "N.m/rad", min = 0) = 5.0 "position gain of each joint";
    parameter Real K_d(unit = "N.m.s/rad", min = 0) = 0.1 "damping gain of each joint";
    parameter Real tau_max(unit = "N.m", min = 0) = 1.0 "torque limit of each joint";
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
  M_f 42 C; rated stress 172 MPa; moduli 28 GPa martensite, 83 GPa austenite; latent heat
  5.78 cal/g = 24.2 kJ/kg).</p>
  <p>SMAWire adds to the paper's Eq 13-16: (1) stress-dependent transformation temperatures, each
  raised by sigma/C with the Clausius-Clapeyron slopes C_A = 13.8 MPa/K and C_M = 8 MPa/K of
  C. Liang and C. A. Rogers, J. Intell. Mater. Syst. Struct. 1 (1990) 207-234, as used by
  L. C. Brinson, J. Intell. Mater. Syst. Struct. 4 (1993) 229-242; the kinetics are the
  stress-free cosine branches in z = T - sigma/C, and the coupling of xi and sigma through Eq 15 is
  solved in closed form. (2) Minor loops in a memoryless differential (Duhem-type) form, the
  'shifted branch': inside the major loop xi moves at the slope the major branch has at the same
  xi, so a reversal follows the major branch translated in temperature through the reversal point
  (differential hysteresis models of SMA wire actuators of this family: S. M. Dutta and
  F. H. Ghorbel, IEEE/ASME Trans. Mechatronics 10 (2005) 189-197). (3) The latent heat of the
  transformation in Eq 16 (Dynalloy's Flexinol data), solved together with the transformation rate.
  (4) A wire temperature limit T_max, the project's choice (120 C): the drive never heats past
  it, and the FMU logs a warning when a state leaves its declared min/max.</p>
  <p>SMADrive is the project's own (the paper gives no drive): the target angle is the pattern's
  reference a preview time ahead plus PI feedback; Eq 15 is solved for the martensite fraction
  that puts the joint there under the stress it must carry (the plant's, the bias spring's and the
  pattern's torque previewed, within sigma_taut..sigma_max); the branch through the present state
  gives the temperature, and Eq 16 solved for the voltage reaches it in tau_lead, latent heat
  included. The feedback gains (K_p 0.5, K_i 0.2 /s) are chosen by measurement on the paper's
  robot standing in lockstep in its start pose (benchmarks/standing.py): without feedback the
  transforming wires creep and it sinks within 2 s; with K_p 1 and K_i 0.5 the loop through the
  wires' thermal lag hunts with a growing swing and the robot falls after 4 s; K_p 0.3 to 0.5 with
  K_i 0.1 to 0.2 let it stand. Model-based feed-forward of this kind is the literature's answer to the limit cycles
  of plain PID on SMA (M. H. Elahinia and H. Ashrafiuon, J. Vib. Acoust. 124 (2002) 566-575, who
  use sliding-mode control instead). Its voltage limit falls to zero over T_guard below T_max and
  over sigma_guard below the rated stress sigma_max (Flexinol's 172 MPa): heating never takes the
  wire past either; a load that the plant puts on the joint can still stretch it past sigma_max,
  and the cooling wire then gives way.</p>
  <p>SelfLockingWormDrive (SMAWormJoint, SMAWormStandalone) is the project's stiff SMA joint: two
  SMAWire bundles (DrivenWire components, each with WireDrive's inversion) pull on the drum of a
  worm that turns the joint's gear N times slower, and a series spring K_t joins the gear to the
  joint (a series elastic actuator: G. A. Pratt and M. M. Williamson, Series elastic actuators,
  IROS 1995). The worm is a massless power screw (R. G. Budynas and J. K. Nisbett, Shigley's
  Mechanical Engineering Design, worm gearing): efficiency tan(lambda)/tan(lambda + rho) driving the
  gear and tan(lambda - rho)/tan(lambda) driven by it, rho = atan(mu), negative (self-locking) when
  rho &gt; lambda; the 5 deg lead of a single-start worm and mu = 0.1 of lubricated steel on bronze at
  low sliding speed give 0.46 and -0.14. Between its two breakaway torques it does not move;
  past one it slips at the rate that relaxes the excess in t_slip (a regularisation of the
  stick-slip, 2 ms, against the wires' thermal seconds). The stiffness it gives: the load cannot
  turn the worm, so the joint holds with both wires cold; but a stretched wire can, so under a
  falling load a pulling wire gives its elastic strain through the worm (docs: the SMA joints).
  Its cost: the friction (the wires do 1/0.46 of the work), metres of wire (the stroke through N),
  and their heat losses.</p></html>"));
end SMAActuators;
