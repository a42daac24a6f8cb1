// Round-belt pulley for a 6 mm O-ring belt (mm): a rim with a toroidal groove,
// a hub with a bore and a keyway, and lightening holes in the web.

rim_d = 60;        // outside diameter
rim_h = 12;        // rim width
belt_d = 6;        // belt cord diameter (the groove is a torus)
web_t = 4;         // web thickness
hub_d = 22;
hub_h = 20;
bore_d = 8;
key_w = 3;         // keyway width
key_depth = 1.5;   // keyway depth beyond the bore
window_d = 10;     // lightening holes
window_r = 18;     // their pitch radius

module window(angle) {
    rotate([0, 0, angle]) translate([window_r, 0, -1])
        cylinder(h = hub_h + 2, d = window_d, $fn = 32);
}

difference() {
    union() {
        difference() {
            cylinder(h = rim_h, d = rim_d, $fn = 96);
            // recess both faces of the rim down to the web
            translate([0, 0, -1]) cylinder(h = (rim_h - web_t) / 2 + 1, d = rim_d - 10, $fn = 96);
            translate([0, 0, (rim_h + web_t) / 2]) cylinder(h = (rim_h - web_t) / 2 + 1, d = rim_d - 10, $fn = 96);
        }
        translate([0, 0, (rim_h - hub_h) / 2]) cylinder(h = hub_h, d = hub_d, $fn = 64);
    }
    // belt groove: a torus around the rim
    translate([0, 0, rim_h / 2])
        rotate_extrude($fn = 96) translate([rim_d / 2, 0, 0]) circle(d = belt_d, $fn = 32);
    translate([0, 0, -5]) cylinder(h = hub_h + 10, d = bore_d, $fn = 32);
    translate([bore_d / 2 - 1, -key_w / 2, -5]) cube([key_depth + 1, key_w, hub_h + 10]);
    window(0);
    window(120);
    window(240);
}
