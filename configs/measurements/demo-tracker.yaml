# The demo measurement (demo.yaml) as tracker software hands it over: the nominals here,
# the measured coordinates in the software's point export (demo-tracker-export.csv: a
# byte-order mark, CRLF line ends, comment and blank lines, a header stating mm, names
# like DOCK-0413::Moving::S1), matched by name. Fits to the same result as demo.yaml.
format: dockctl.measurement/1
instrument:
  name: virtual laser tracker
  accuracy: {fixed_um: 15.0, per_m_um: 6.0, coverage_factor: 1.0}
  reference_measured: demo-tracker-export.csv
  reference_points:
  - {name: R1, nominal_mm: [-3000.0, -1500.0, 0.0]}
  - {name: R2, nominal_mm: [2000.0, -1500.0, 0.0]}
  - {name: R3, nominal_mm: [2000.0, 1800.0, 0.0]}
  - {name: R4, nominal_mm: [-3000.0, 1800.0, 300.0]}
  - {name: R5, nominal_mm: [-500.0, 2500.0, 2000.0]}
mating:
  contact_pose: [2600.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  measured: demo-tracker-export.csv
  points:
  - {name: M1, nominal_mm: [1300.0, 186.1955, 107.5]}
  - {name: M2, nominal_mm: [1300.0, -186.1955, 107.5]}
  - {name: M3, nominal_mm: [1300.0, -186.1955, -107.5]}
  - {name: M4, nominal_mm: [1300.0, 186.1955, -107.5]}
  - {name: M5, nominal_mm: [-1300.0, 215.0, 0.0]}
  - {name: M6, nominal_mm: [-1300.0, 0.0, 215.0]}
  - {name: M7, nominal_mm: [-1300.0, -215.0, 0.0]}
  - {name: M8, nominal_mm: [-1300.0, -0.0, -215.0]}
moving:
  measured: demo-tracker-export.csv
  points:
  - {name: S1, nominal_mm: [-1300.0, 186.1955, 107.5]}
  - {name: S2, nominal_mm: [-1300.0, -186.1955, 107.5]}
  - {name: S3, nominal_mm: [-1300.0, -186.1955, -107.5]}
  - {name: S4, nominal_mm: [-1300.0, 186.1955, -107.5]}
  - {name: S5, nominal_mm: [1300.0, 215.0, 0.0]}
  - {name: S6, nominal_mm: [1300.0, 0.0, 215.0]}
  - {name: S7, nominal_mm: [1300.0, -215.0, 0.0]}
  - {name: S8, nominal_mm: [1300.0, -0.0, -215.0]}
docking: {standoff_mm: 20.0, insertion: -x}
