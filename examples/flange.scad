// Weld-neck pipe flange, about DN25 PN40 (dimensions in mm).
// A flange disc with four bolt holes, a tapered neck and a through bore.

flange_d = 115;      // outside diameter of the disc
flange_t = 18;       // disc thickness
neck_base_d = 52;    // neck diameter where it meets the disc
neck_top_d = 38;     // neck diameter at the weld end
neck_h = 32;         // neck height above the disc
bore_d = 28.5;       // bore (pipe inside diameter)
bolt_circle_d = 85;  // pitch circle of the bolt holes
bolt_d = 14;         // M12 clearance holes
chamfer = 1.5;       // 45 degree chamfer on the disc's top edge

module bolt_hole(angle) {
    rotate([0, 0, angle])
        translate([bolt_circle_d / 2, 0, -1])
            cylinder(h = flange_t + 2, d = bolt_d, $fn = 32);
}

difference() {
    union() {
        cylinder(h = flange_t - chamfer, d = flange_d, $fn = 96);
        translate([0, 0, flange_t - chamfer])
            cylinder(h = chamfer, d1 = flange_d, d2 = flange_d - 2 * chamfer, $fn = 96);
        translate([0, 0, flange_t])
            cylinder(h = neck_h, d1 = neck_base_d, d2 = neck_top_d, $fn = 64);
    }
    translate([0, 0, -1])
        cylinder(h = flange_t + neck_h + 2, d = bore_d, $fn = 64);
    bolt_hole(45);
    bolt_hole(135);
    bolt_hole(225);
    bolt_hole(315);
}
