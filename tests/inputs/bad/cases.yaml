# The bad-input corpus of tests/test_bad_inputs.py (issue 9): every case runs
# `flexplan <argv>` and must end with `exit`, nothing on stdout that a script could take
# for data, and exactly one stderr line `flexplan: error: FILE: FIELD: message` that
# contains every string of `contains` (the file name and the field path first).
#
# Placeholders in argv: {bad} this folder, {molds} and {plies} the shipped inputs,
# {tmp} a fresh temporary folder (outputs given with -o there must not appear).
# Optional keys: `stdin` (a file fed to standard input), `subprocess: true` (run as a
# real process, to prove no traceback reaches stderr).

# --------------------------------------------------------------- mold files: syntax
- id: mold-yaml-syntax
  argv: [check, "{bad}/mold-yaml-syntax.yaml", --ply, "{plies}/krogh2019-ex1.yaml"]
  contains: [mold-yaml-syntax.yaml, YAML syntax error, line 12]
  subprocess: true
- id: mold-yaml-tab
  argv: [targets, "{bad}/mold-yaml-tab.yaml", --ply, "{plies}/krogh2019-ex1.yaml",
         -o, "{tmp}/targets.json"]
  contains: [mold-yaml-tab.yaml, YAML syntax error, line 4]
- id: mold-empty
  argv: [check, "{bad}/mold-empty.yaml", --ply, "{plies}/krogh2019-ex1.yaml"]
  contains: [mold-empty.yaml, empty]
  subprocess: true
- id: mold-only-comments
  argv: [check, "{bad}/mold-only-comments.yaml", --ply, "{plies}/krogh2019-ex1.yaml"]
  contains: [mold-only-comments.yaml, no content]
- id: mold-top-list
  argv: [check, "{bad}/mold-top-list.yaml", --ply, "{plies}/krogh2019-ex1.yaml"]
  contains: [mold-top-list.yaml, top level, mapping, list]
- id: mold-top-scalar
  argv: [check, "{bad}/mold-top-scalar.yaml", --ply, "{plies}/krogh2019-ex1.yaml"]
  contains: [mold-top-scalar.yaml, top level, mapping]
# --------------------------------------------------------------- mold files: values
- id: mold-nan-coefficient
  argv: [targets, "{bad}/mold-nan-coef.yaml", --ply, "{plies}/krogh2019-ex1.yaml",
         -o, "{tmp}/targets.json"]
  contains: [mold-nan-coef.yaml, "surface.terms.x:", finite]
- id: mold-inf-domain
  argv: [check, "{bad}/mold-inf-domain.yaml", --ply, "{plies}/krogh2019-ex1.yaml"]
  contains: [mold-inf-domain.yaml, "surface.domain.x[1]:", finite]
- id: mold-unknown-variable
  argv: [check, "{bad}/mold-unknown-variable.yaml", --ply, "{plies}/krogh2019-ex1.yaml"]
  contains: [mold-unknown-variable.yaml, "surface.terms:", "'z^2'"]
  subprocess: true
- id: mold-unknown-variable-product
  argv: [check, "{bad}/mold-unknown-variable-product.yaml", --ply,
         "{plies}/krogh2019-ex1.yaml"]
  contains: [mold-unknown-variable-product.yaml, "surface.terms:", "'x*q'"]
- id: mold-monomial-caret
  argv: [check, "{bad}/mold-monomial-caret.yaml", --ply, "{plies}/krogh2019-ex1.yaml"]
  contains: [mold-monomial-caret.yaml, "surface.terms:", "'x^'"]
- id: mold-monomial-coefficient
  argv: [check, "{bad}/mold-monomial-coefficient.yaml", --ply, "{plies}/krogh2019-ex1.yaml"]
  contains: [mold-monomial-coefficient.yaml, "surface.terms:", "'2x'"]
- id: mold-monomial-negative-power
  argv: [check, "{bad}/mold-monomial-negative.yaml", --ply, "{plies}/krogh2019-ex1.yaml"]
  contains: [mold-monomial-negative.yaml, "surface.terms:", "'x^-1'"]
- id: mold-2d-with-y-term
  argv: [check, "{bad}/mold-2d-with-y.yaml", --ply, "{plies}/krogh2019-2d.yaml"]
  contains: [mold-2d-with-y.yaml, "surface:", "'x*y'", contains y]
- id: mold-domain-decreasing
  argv: [check, "{bad}/mold-domain-decreasing.yaml", --ply, "{plies}/krogh2019-ex1.yaml"]
  contains: [mold-domain-decreasing.yaml, "surface.domain.x:", increasing]
- id: mold-domain-three-values
  argv: [check, "{bad}/mold-domain-three-values.yaml", --ply, "{plies}/krogh2019-ex1.yaml"]
  contains: [mold-domain-three-values.yaml, "surface.domain.x:", at most 2]
- id: mold-terms-string
  argv: [check, "{bad}/mold-terms-string.yaml", --ply, "{plies}/krogh2019-ex1.yaml"]
  contains: [mold-terms-string.yaml, "surface.terms:", dictionary]
- id: mold-coefficient-string
  argv: [check, "{bad}/mold-coef-string.yaml", --ply, "{plies}/krogh2019-ex1.yaml"]
  contains: [mold-coef-string.yaml, "surface.terms.x:", number]
- id: mold-terms-empty
  argv: [check, "{bad}/mold-terms-empty.yaml", --ply, "{plies}/krogh2019-ex1.yaml"]
  contains: [mold-terms-empty.yaml, "surface.terms:", at least 1]
- id: mold-missing-surface
  argv: [check, "{bad}/mold-missing-surface.yaml", --ply, "{plies}/krogh2019-ex1.yaml"]
  contains: [mold-missing-surface.yaml, "surface:", missing]
- id: mold-missing-name
  argv: [check, "{bad}/mold-missing-name.yaml", --ply, "{plies}/krogh2019-ex1.yaml"]
  contains: [mold-missing-name.yaml, "name:", missing]
- id: mold-unknown-key-top
  argv: [check, "{bad}/mold-unknown-key-top.yaml", --ply, "{plies}/krogh2019-ex1.yaml"]
  contains: [mold-unknown-key-top.yaml, "colour:", unknown key]
- id: mold-unknown-key-depth-3
  argv: [check, "{bad}/mold-unknown-key-deep.yaml", --ply, "{plies}/krogh2019-ex1.yaml"]
  contains: [mold-unknown-key-deep.yaml, "surface.domain.z:", unknown key]
- id: mold-unknown-kind
  argv: [check, "{bad}/mold-unknown-kind.yaml", --ply, "{plies}/krogh2019-ex1.yaml"]
  contains: [mold-unknown-kind.yaml, "surface.kind:", polynomial]
# --------------------------------------------------------------- the file system
- id: missing-file
  argv: [check, "{bad}/does-not-exist.yaml", --ply, "{plies}/krogh2019-ex1.yaml"]
  contains: [does-not-exist.yaml, not found]
  subprocess: true
- id: directory-instead-of-file
  argv: [check, "{molds}", --ply, "{plies}/krogh2019-ex1.yaml"]
  contains: [molds, directory]
- id: ply-is-a-directory
  argv: [targets, "{molds}/krogh2019-3d.yaml", --ply, "{bad}", -o, "{tmp}/targets.json"]
  contains: [bad, directory]
# A path through a regular file cannot be opened, even by root (ENOTDIR); the chmod-000
# case is test_unreadable_file, which drops to an unprivileged user when run as root.
- id: path-through-a-file
  argv: [check, "{molds}/krogh2019-3d.yaml/x.yaml", --ply, "{plies}/krogh2019-ex1.yaml"]
  contains: [krogh2019-3d.yaml/x.yaml, cannot be read, Not a directory]
- id: output-inside-a-file
  argv: [targets, "{molds}/krogh2019-3d.yaml", --ply, "{plies}/krogh2019-ex1.yaml",
         -o, "{molds}/krogh2019-3d.yaml/targets.json"]
  contains: [krogh2019-3d.yaml/targets.json, cannot write]
- id: output-is-a-directory
  argv: [simulate, "{molds}/krogh2019-3d.yaml", --ply, "{plies}/krogh2019-ex1.yaml",
         --grippers, "{bad}/pos-valid.json", -o, "{tmp}"]
  contains: ["{tmp}", cannot write]
- id: stdin-twice
  argv: [check, "-", --ply, "-"]
  stdin: "{plies}/krogh2019-ex1.yaml"
  contains: ["<stdin>", mold and ply]
- id: stdin-bad-ply
  argv: [check, "{molds}/krogh2019-3d.yaml", --ply, "-"]
  stdin: "{bad}/ply-ei-zero.yaml"
  contains: ["<stdin>", "material.EI:", greater than 0]
# --------------------------------------------------------------- ply files
- id: ply-huge-grid
  argv: [check, "{molds}/krogh2019-3d.yaml", --ply, "{bad}/ply-huge-grid.yaml"]
  contains: [ply-huge-grid.yaml, "grippers.nx:", less than or equal to 20]
  subprocess: true
- id: ply-ei-zero
  argv: [targets, "{molds}/krogh2019-3d.yaml", --ply, "{bad}/ply-ei-zero.yaml",
         -o, "{tmp}/targets.json"]
  contains: [ply-ei-zero.yaml, "material.EI:", greater than 0]
- id: ply-mg-negative
  argv: [check, "{molds}/krogh2019-3d.yaml", --ply, "{bad}/ply-mg-negative.yaml"]
  contains: [ply-mg-negative.yaml, "material.mg:", greater than 0]
- id: ply-pitch-nan
  argv: [check, "{molds}/krogh2019-3d.yaml", --ply, "{bad}/ply-pitch-nan.yaml"]
  contains: [ply-pitch-nan.yaml, "grippers.pitch_x:", finite]
- id: ply-size-inf
  argv: [check, "{molds}/krogh2019-3d.yaml", --ply, "{bad}/ply-size-inf.yaml"]
  contains: [ply-size-inf.yaml, "dimensions.size_x:", finite]
- id: ply-nx-string
  argv: [check, "{molds}/krogh2019-3d.yaml", --ply, "{bad}/ply-nx-string.yaml"]
  contains: [ply-nx-string.yaml, "grippers.nx:", integer]
- id: ply-nx-fractional
  argv: [check, "{molds}/krogh2019-3d.yaml", --ply, "{bad}/ply-nx-float.yaml"]
  contains: [ply-nx-float.yaml, "grippers.nx:", integer]
- id: ply-missing-nx
  argv: [check, "{molds}/krogh2019-3d.yaml", --ply, "{bad}/ply-missing-nx.yaml"]
  contains: [ply-missing-nx.yaml, "grippers.nx:", missing]
- id: ply-missing-name
  argv: [check, "{molds}/krogh2019-3d.yaml", --ply, "{bad}/ply-missing-name.yaml"]
  contains: [ply-missing-name.yaml, "name:", missing]
- id: ply-missing-targets
  argv: [check, "{molds}/krogh2019-3d.yaml", --ply, "{bad}/ply-missing-targets.yaml"]
  contains: [ply-missing-targets.yaml, "targets:", missing]
- id: ply-material-not-a-mapping
  argv: [check, "{molds}/krogh2019-3d.yaml", --ply, "{bad}/ply-material-not-mapping.yaml"]
  contains: [ply-material-not-mapping.yaml, "material:", dictionary]
- id: ply-unknown-key-material
  argv: [check, "{molds}/krogh2019-3d.yaml", --ply, "{bad}/ply-unknown-key-material.yaml"]
  contains: [ply-unknown-key-material.yaml, "material.colour:", unknown key]
- id: ply-unknown-key-optimization
  argv: [check, "{molds}/krogh2019-3d.yaml", --ply, "{bad}/ply-unknown-key-optimization.yaml"]
  contains: [ply-unknown-key-optimization.yaml, "optimization.beta_degrees:", unknown key]
- id: ply-locking-angle-90
  argv: [check, "{molds}/krogh2019-3d.yaml", --ply, "{bad}/ply-locking-angle-90.yaml"]
  contains: [ply-locking-angle-90.yaml, "material.locking_angle_deg:", less than 90]
- id: ply-grid-wider-than-ply
  argv: [check, "{molds}/krogh2019-3d.yaml", --ply, "{bad}/ply-grid-wider-than-ply.yaml"]
  contains: [ply-grid-wider-than-ply.yaml, "dimensions.size_x:", spans]
- id: ply-seed-not-in-grid
  argv: [check, "{molds}/krogh2019-3d.yaml", --ply, "{bad}/ply-seed-unknown.yaml"]
  contains: [ply-seed-unknown.yaml, "seed:", g3_3, 2x2 grid]
- id: ply-seed-malformed
  argv: [check, "{molds}/krogh2019-3d.yaml", --ply, "{bad}/ply-seed-malformed.yaml"]
  contains: [ply-seed-malformed.yaml, "seed:", "g<i>_<j>"]
- id: ply-kinematic-without-at
  argv: [check, "{molds}/krogh2019-3d.yaml", --ply, "{bad}/ply-kinematic-no-at.yaml"]
  contains: [ply-kinematic-no-at.yaml, "targets:", "'at'"]
- id: ply-step-too-large
  argv: [check, "{molds}/krogh2019-3d.yaml", --ply, "{bad}/ply-step-too-large.yaml"]
  contains: [ply-step-too-large.yaml, "targets.step:", "0.05"]
- id: ply-origin-off-the-ply
  argv: [check, "{molds}/krogh2019-3d.yaml", --ply, "{bad}/ply-origin-off-ply.yaml"]
  contains: [ply-origin-off-ply.yaml, "targets.origin:", not on the ply]
- id: ply-net-leaves-domain
  argv: [targets, "{molds}/krogh2019-3d.yaml", --ply, "{bad}/ply-net-leaves-domain.yaml",
         -o, "{tmp}/targets.json"]
  contains: [ply-net-leaves-domain.yaml, "targets:", leaves the mold's domain]
  subprocess: true
- id: ply-origin-lands-outside-domain
  argv: [check, "{molds}/krogh2019-3d.yaml", --ply, "{bad}/ply-at-outside-domain.yaml"]
  contains: [ply-at-outside-domain.yaml, "targets:", leaves the mold's domain]
- id: ply-height-and-z
  argv: [check, "{molds}/krogh2019-3d.yaml", --ply, "{bad}/ply-height-and-z.yaml"]
  contains: [ply-height-and-z.yaml, "start:", not both]
- id: ply-start-below-mold
  argv: [check, "{molds}/krogh2019-3d.yaml", --ply, "{bad}/ply-start-below-mold.yaml"]
  contains: [ply-start-below-mold.yaml, "start:", below the mold]
- id: ply-start-positions-incomplete
  argv: [check, "{molds}/krogh2019-3d.yaml", --ply,
         "{bad}/ply-start-positions-incomplete.yaml"]
  contains: [ply-start-positions-incomplete.yaml, "start.positions:", missing, g2_2]
- id: ply-motion-zero-velocity
  argv: [check, "{molds}/krogh2019-3d.yaml", --ply, "{bad}/ply-motion-zero.yaml"]
  contains: [ply-motion-zero.yaml, "motion.v_max[0]:", greater than 0]
- id: ply-motion-rate-zero
  argv: [check, "{molds}/krogh2019-3d.yaml", --ply, "{bad}/ply-motion-rate-zero.yaml"]
  contains: [ply-motion-rate-zero.yaml, "motion.rate_hz:", greater than 0]
- id: ply-motion-two-axes
  argv: [check, "{molds}/krogh2019-3d.yaml", --ply, "{bad}/ply-motion-wrong-shape.yaml"]
  contains: [ply-motion-wrong-shape.yaml, "motion.j_max:", at least 3]
- id: ply-cmin-above-cmax
  argv: [check, "{molds}/krogh2019-3d.yaml", --ply, "{bad}/ply-cmin-above-cmax.yaml"]
  contains: [ply-cmin-above-cmax.yaml, "optimization:", c_min_seg, c_max_seg]
- id: ply-unknown-preset
  argv: [check, "{molds}/krogh2019-3d.yaml", --ply, "{bad}/ply-preset-unknown.yaml"]
  contains: [ply-preset-unknown.yaml, "optimization.preset:", paper-2d]
- id: ply-2d-on-3d-mold
  argv: [check, "{molds}/krogh2019-3d.yaml", --ply, "{bad}/ply-2d-strip.yaml"]
  contains: [ply-2d-strip.yaml, "grippers.ny:", 2D z(x) mold, krogh2019-3d.yaml]
- id: ply-3d-on-2d-mold
  argv: [check, "{molds}/krogh2019-2d.yaml", --ply, "{plies}/krogh2019-ex1.yaml"]
  contains: [krogh2019-ex1.yaml, "grippers.ny:", 3D z(x, y) mold, krogh2019-2d.yaml]
- id: ply-strip-with-width
  argv: [check, "{molds}/krogh2019-2d.yaml", --ply, "{bad}/ply-2d-strip-with-width.yaml"]
  contains: [ply-2d-strip-with-width.yaml, "dimensions.size_y:", size_y 0]
- id: ply-not-utf8
  argv: [check, "{molds}/krogh2019-3d.yaml", --ply, "{bad}/ply-not-utf8.yaml"]
  contains: [ply-not-utf8.yaml, UTF-8]
  subprocess: true
# --------------------------------------------------------------- explicit targets
- id: explicit-missing-gripper
  argv: [check, "{molds}/flat-parallelogram.yaml", --ply,
         "{bad}/ply-explicit-missing-gripper.yaml"]
  contains: [ply-explicit-missing-gripper.yaml, "targets.points:", missing gripper g3_2]
- id: explicit-unknown-gripper
  argv: [check, "{molds}/flat-parallelogram.yaml", --ply,
         "{bad}/ply-explicit-unknown-gripper.yaml"]
  contains: [ply-explicit-unknown-gripper.yaml, "targets.points:", g4_1, 3x2 grid]
- id: explicit-malformed-id
  argv: [check, "{molds}/flat-parallelogram.yaml", --ply, "{bad}/ply-explicit-bad-id.yaml"]
  contains: [ply-explicit-bad-id.yaml, "targets.points:", "'gripper2'"]
- id: explicit-target-off-the-mold
  argv: [targets, "{molds}/flat-parallelogram.yaml", --ply,
         "{bad}/ply-explicit-off-mold.yaml", -o, "{tmp}/targets.json"]
  contains: [ply-explicit-off-mold.yaml, "targets.points.g2_2:", off the mold]
- id: explicit-target-outside-domain
  argv: [check, "{molds}/flat-parallelogram.yaml", --ply,
         "{bad}/ply-explicit-outside-domain.yaml"]
  contains: [ply-explicit-outside-domain.yaml, "targets.points.g3_2:", outside the mold's domain]
- id: explicit-point-two-values
  argv: [check, "{molds}/flat-parallelogram.yaml", --ply,
         "{bad}/ply-explicit-point-two-values.yaml"]
  contains: [ply-explicit-point-two-values.yaml, "targets.points.g1_1:", at least 3]
- id: explicit-without-points
  argv: [check, "{molds}/flat-parallelogram.yaml", --ply, "{bad}/ply-explicit-no-points.yaml"]
  contains: [ply-explicit-no-points.yaml, "targets:", needs points]
# --------------------------------------------------------------- simulate: positions
- id: positions-missing-gripper
  argv: [simulate, "{molds}/krogh2019-3d.yaml", --ply, "{plies}/krogh2019-ex1.yaml",
         --grippers, "{bad}/pos-missing-gripper.json", -o, "{tmp}/state.json"]
  contains: [pos-missing-gripper.json, "g2_2:", missing gripper]
  subprocess: true
- id: positions-extra-id
  argv: [simulate, "{molds}/krogh2019-3d.yaml", --ply, "{plies}/krogh2019-ex1.yaml",
         --grippers, "{bad}/pos-extra-id.json"]
  contains: [pos-extra-id.json, "g3_1:", unknown gripper]
- id: positions-nan
  argv: [simulate, "{molds}/krogh2019-3d.yaml", --ply, "{plies}/krogh2019-ex1.yaml",
         --grippers, "{bad}/pos-nan.json"]
  contains: [pos-nan.json, "g1_1:", finite]
- id: positions-infinity
  argv: [simulate, "{molds}/krogh2019-3d.yaml", --ply, "{plies}/krogh2019-ex1.yaml",
         --grippers, "{bad}/pos-infinity.json"]
  contains: [pos-infinity.json, "g1_1:", finite]
- id: positions-wrong-shape
  argv: [simulate, "{molds}/krogh2019-3d.yaml", --ply, "{plies}/krogh2019-ex1.yaml",
         --grippers, "{bad}/pos-wrong-shape.json"]
  contains: [pos-wrong-shape.json, "g2_1:", "[x, y, z]"]
- id: positions-string-coordinates
  argv: [simulate, "{molds}/krogh2019-3d.yaml", --ply, "{plies}/krogh2019-ex1.yaml",
         --grippers, "{bad}/pos-string-coordinate.json"]
  contains: [pos-string-coordinate.json, "g1_2:", "[x, y, z]"]
- id: positions-not-json
  argv: [simulate, "{molds}/krogh2019-3d.yaml", --ply, "{plies}/krogh2019-ex1.yaml",
         --grippers, "{bad}/pos-not-json.json"]
  contains: [pos-not-json.json, not valid JSON, line 1]
- id: positions-top-level-list
  argv: [simulate, "{molds}/krogh2019-3d.yaml", --ply, "{plies}/krogh2019-ex1.yaml",
         --grippers, "{bad}/pos-top-list.json"]
  contains: [pos-top-list.json, JSON object]
- id: positions-empty
  argv: [simulate, "{molds}/krogh2019-3d.yaml", --ply, "{plies}/krogh2019-ex1.yaml",
         --grippers, "{bad}/pos-empty.json"]
  contains: [pos-empty.json, not valid JSON]
- id: positions-too-far
  argv: [simulate, "{molds}/krogh2019-3d.yaml", --ply, "{plies}/krogh2019-ex1.yaml",
         --grippers, "{bad}/pos-huge.json"]
  contains: [pos-huge.json, "g1_1:", within]
- id: positions-coincident
  argv: [simulate, "{molds}/krogh2019-3d.yaml", --ply, "{plies}/krogh2019-ex1.yaml",
         --grippers, "{bad}/pos-coincident.json"]
  contains: [pos-coincident.json, "g2_1:", g1_1 and g2_1, horizontal span]
- id: positions-2d-off-plane
  argv: [simulate, "{molds}/krogh2019-2d.yaml", --ply, "{plies}/krogh2019-2d.yaml",
         --grippers, "{bad}/pos-2d-off-plane.json"]
  contains: [pos-2d-off-plane.json, "g2_1:", y = 0]
- id: positions-stdin-twice
  argv: [simulate, "{molds}/krogh2019-3d.yaml", --ply, "-", --grippers, "-"]
  stdin: "{plies}/krogh2019-ex1.yaml"
  contains: ["<stdin>", ply and grippers]
# --------------------------------------------------------------- simulate: contact state
- id: contact-not-an-object
  argv: [simulate, "{molds}/krogh2019-3d.yaml", --ply, "{plies}/krogh2019-ex1.yaml",
         --grippers, "{bad}/pos-valid.json", --contact, "{bad}/contact-not-object.json"]
  contains: [contact-not-object.json, JSON object]
- id: contact-unknown-gripper
  argv: [simulate, "{molds}/krogh2019-3d.yaml", --ply, "{plies}/krogh2019-ex1.yaml",
         --grippers, "{bad}/pos-valid.json", --contact, "{bad}/contact-unknown-gripper.json",
         -o, "{tmp}/state.json"]
  contains: [contact-unknown-gripper.json, "placed.g9_9:", unknown gripper]
- id: contact-unknown-cable
  argv: [simulate, "{molds}/krogh2019-3d.yaml", --ply, "{plies}/krogh2019-ex1.yaml",
         --grippers, "{bad}/pos-valid.json", --contact, "{bad}/contact-unknown-cable.json"]
  contains: [contact-unknown-cable.json, "intervals[0].cable:", unknown cable]
- id: contact-nan
  argv: [simulate, "{molds}/krogh2019-3d.yaml", --ply, "{plies}/krogh2019-ex1.yaml",
         --grippers, "{bad}/pos-valid.json", --contact, "{bad}/contact-nan.json"]
  contains: [contact-nan.json, "placed.g1_1:", finite]
  subprocess: true
- id: contact-not-json
  argv: [simulate, "{molds}/krogh2019-3d.yaml", --ply, "{plies}/krogh2019-ex1.yaml",
         --grippers, "{bad}/pos-valid.json", --contact, "{bad}/contact-not-json.json"]
  contains: [contact-not-json.json, not valid JSON]
# --------------------------------------------------------------- plan --settings
# Each fails validation before planning starts, so no optimizer runs.
- id: settings-beta-out-of-range
  argv: [plan, "{molds}/krogh2019-3d.yaml", --ply, "{plies}/krogh2019-ex1.yaml",
         --settings, "{bad}/settings-beta-out-of-range.yaml", -o, "{tmp}/plan"]
  contains: [settings-beta-out-of-range.yaml, "optimization.beta_deg:", less than 180]
  subprocess: true
- id: settings-unknown-key
  argv: [plan, "{molds}/krogh2019-3d.yaml", --ply, "{plies}/krogh2019-ex1.yaml",
         --settings, "{bad}/settings-unknown-key.yaml", -o, "{tmp}/plan"]
  contains: [settings-unknown-key.yaml, "quality.max_wrinkles:", unknown key]
- id: settings-cmin-above-cmax
  argv: [plan, "{molds}/krogh2019-3d.yaml", --ply, "{plies}/krogh2019-ex1.yaml",
         --settings, "{bad}/settings-cmin-above-cmax.yaml", -o, "{tmp}/plan"]
  contains: [settings-cmin-above-cmax.yaml, "optimization:", c_min_seg]
- id: settings-rate-zero
  argv: [plan, "{molds}/krogh2019-3d.yaml", --ply, "{plies}/krogh2019-ex1.yaml",
         --settings, "{bad}/settings-rate-zero.yaml", -o, "{tmp}/plan"]
  contains: [settings-rate-zero.yaml, "motion.rate_hz:", greater than 0]
- id: settings-top-level-list
  argv: [plan, "{molds}/krogh2019-3d.yaml", --ply, "{plies}/krogh2019-ex1.yaml",
         --settings, "{bad}/settings-top-list.yaml", -o, "{tmp}/plan"]
  contains: [settings-top-list.yaml, top level, mapping]
- id: settings-missing-file
  argv: [plan, "{molds}/krogh2019-3d.yaml", --ply, "{plies}/krogh2019-ex1.yaml",
         --settings, "{bad}/no-settings-here.yaml", -o, "{tmp}/plan"]
  contains: [no-settings-here.yaml, not found]
- id: plan-bad-ply
  argv: [plan, "{molds}/krogh2019-3d.yaml", --ply, "{bad}/ply-net-leaves-domain.yaml",
         -o, "{tmp}/plan"]
  contains: [ply-net-leaves-domain.yaml, "targets:", leaves the mold's domain]
- id: positions-stretch-the-ply
  argv: [simulate, "{molds}/krogh2019-3d.yaml", --ply, "{plies}/krogh2019-ex1.yaml",
         --grippers, "{bad}/pos-stretched.json"]
  contains: [pos-stretched.json, "g2_1:", g1_1 and g2_1, more than the 150.00 mm of fabric]
- id: ply-huge-size
  argv: [targets, "{molds}/krogh2019-3d.yaml", --ply, "{bad}/ply-huge-size.yaml",
         -o, "{tmp}/targets.json"]
  contains: [ply-huge-size.yaml, "targets.step:", nodes, larger step]
  subprocess: true
- id: mold-huge-coefficient
  argv: [check, "{bad}/mold-huge-coefficient.yaml", --ply, "{plies}/saddle-3x2.yaml"]
  contains: [mold-huge-coefficient.yaml, "surface.terms:", "+-100 m"]
  subprocess: true
- id: ply-start-spacing-negative
  argv: [check, "{molds}/krogh2019-3d.yaml", --ply, "{bad}/ply-start-spacing-negative.yaml"]
  contains: [ply-start-spacing-negative.yaml, "start.spacing:", greater than 0]
- id: ply-origin-word
  argv: [check, "{molds}/krogh2019-3d.yaml", --ply, "{bad}/ply-origin-word.yaml"]
  contains: [ply-origin-word.yaml, "targets.origin:", centre]
