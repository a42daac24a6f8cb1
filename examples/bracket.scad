// L-shaped angle bracket for M6 screws, with a stiffening gusset (mm).

width = 60;        // along x
depth = 45;        // base plate, along y
height = 50;       // upright plate, along z
t = 6;             // plate thickness
hole_d = 6.6;      // M6 clearance
slot_l = 10;       // slot length in the upright (adjustment travel)
gusset_t = 5;      // gusset thickness
gusset_l = 30;     // gusset leg length on each plate

module base_hole(x, y) {
    translate([x, y, -1]) cylinder(h = t + 2, d = hole_d, $fn = 24);
}

// A slot through the upright: two half-rounds and a box between them.
module slot(x, z) {
    translate([x, -1, z]) {
        rotate([-90, 0, 0]) cylinder(h = t + 2, d = hole_d, $fn = 24);
        translate([0, 0, slot_l]) rotate([-90, 0, 0]) cylinder(h = t + 2, d = hole_d, $fn = 24);
        translate([-hole_d / 2, 0, 0]) cube([hole_d, t + 2, slot_l]);
    }
}

// Triangular gusset in the x = const plane: a square cut by a diagonal half-space.
module gusset() {
    translate([(width - gusset_t) / 2, 0, 0])
        difference() {
            cube([gusset_t, gusset_l + t, gusset_l + t]);
            translate([-1, t + gusset_l, t])
                rotate([45, 0, 0])
                    cube([gusset_t + 2, 2 * gusset_l, 2 * gusset_l]);
        }
}

difference() {
    union() {
        cube([width, depth, t]);   // base plate
        cube([width, t, height]);  // upright plate
        gusset();
    }
    base_hole(12, 30);
    base_hole(width - 12, 30);
    slot(12, 20);
    slot(width - 12, 20);
}
