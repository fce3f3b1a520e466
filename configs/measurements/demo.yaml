# written by the virtual tracker: python -m dockctl.virtual_axes.tracker --true-pose 500.19,158.33,1220,1.5,1.15,2.3 --seed 1
format: dockctl.measurement/1
instrument:
  name: virtual laser tracker
  accuracy: {fixed_um: 15.0, per_m_um: 6.0, coverage_factor: 1.0}
  reference_points:
  - name: R1
    nominal_mm: [-3000.0, -1500.0, 0.0]
    measured_mm: [1466.6853, 2672.1868, -401.1532]
  - name: R2
    nominal_mm: [2000.0, -1500.0, 0.0]
    measured_mm: [2760.5247, -2157.4502, -420.7098]
  - name: R3
    nominal_mm: [2000.0, 1800.0, 0.0]
    measured_mm: [5947.6139, -1303.8681, -357.6254]
  - name: R4
    nominal_mm: [-3000.0, 1800.0, 300.0]
    measured_mm: [4648.5224, 3523.1281, -38.1123]
  - name: R5
    nominal_mm: [-500.0, 2500.0, 2000.0]
    measured_mm: [5941.7939, 1274.5275, 1665.1114]
mating:
  contact_pose: [2600.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  points:
  - name: M1
    nominal_mm: [1300.0, 186.1955, 107.5]
    measured_mm: [3725.7434, 1056.2542, 1012.4784]
  - name: M2
    nominal_mm: [1300.0, -186.1955, 107.5]
    measured_mm: [3370.4, 961.0768, 954.296]
  - name: M3
    nominal_mm: [1300.0, -186.1955, -107.5]
    measured_mm: [3400.6685, 977.9571, 742.1372]
  - name: M4
    nominal_mm: [1300.0, 186.1955, -107.5]
    measured_mm: [3755.8643, 1073.0025, 800.2875]
  - name: M5
    nominal_mm: [-1300.0, 215.0, 0.0]
    measured_mm: [3080.7397, 3577.4541, 1011.5213]
  - name: M6
    nominal_mm: [-1300.0, 0.0, 215.0]
    measured_mm: [2845.4721, 3505.6292, 1190.0927]
  - name: M7
    nominal_mm: [-1300.0, -215.0, 0.0]
    measured_mm: [2670.5888, 3467.5831, 944.3429]
  - name: M8
    nominal_mm: [-1300.0, -0.0, -215.0]
    measured_mm: [2905.8586, 3539.2531, 765.7251]
moving:
  points:
  - name: S1
    nominal_mm: [-1300.0, 186.1955, 107.5]
    measured_mm: [3756.0701, 1003.8492, 985.426]
  - name: S2
    nominal_mm: [-1300.0, -186.1955, 107.5]
    measured_mm: [3399.525, 898.6591, 963.3628]
  - name: S3
    nominal_mm: [-1300.0, -186.1955, -107.5]
    measured_mm: [3410.3271, 907.1526, 748.7857]
  - name: S4
    nominal_mm: [-1300.0, 186.1955, -107.5]
    measured_mm: [3766.8848, 1012.3891, 770.903]
  - name: S5
    nominal_mm: [1300.0, 215.0, 0.0]
    measured_mm: [4528.0956, -1475.6959, 818.8203]
  - name: S6
    nominal_mm: [1300.0, 0.0, 215.0]
    measured_mm: [4311.5262, -1544.9707, 1020.6924]
  - name: S7
    nominal_mm: [1300.0, -215.0, 0.0]
    measured_mm: [4116.4359, -1597.2586, 793.3261]
  - name: S8
    nominal_mm: [1300.0, -0.0, -215.0]
    measured_mm: [4333.0823, -1527.9982, 591.4866]
docking: {standoff_mm: 20.0, insertion: -x}
