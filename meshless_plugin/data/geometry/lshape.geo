// L-shaped domain (0,1)^2 minus [0.5,1]x[0.5,1], with a re-entrant corner at (0.5, 0.5).
// Physical groups: surface 1 "domain"; curves 11 "bottom" (y=0), 12 "right" (x=1, 0<y<0.5),
// 13 "notch" (the two re-entrant edges), 14 "top" (y=1, 0<x<0.5), 15 "left" (x=0).
// Mesh size from lc (override with gmsh -setnumber lc 0.05).
If (!Exists(lc))
  lc = 0.1;
EndIf
Point(1) = {0.0, 0.0, 0, lc};
Point(2) = {1.0, 0.0, 0, lc};
Point(3) = {1.0, 0.5, 0, lc};
Point(4) = {0.5, 0.5, 0, lc / 4};
Point(5) = {0.5, 1.0, 0, lc};
Point(6) = {0.0, 1.0, 0, lc};
Line(1) = {1, 2};
Line(2) = {2, 3};
Line(3) = {3, 4};
Line(4) = {4, 5};
Line(5) = {5, 6};
Line(6) = {6, 1};
Curve Loop(1) = {1, 2, 3, 4, 5, 6};
Plane Surface(1) = {1};
Physical Surface("domain", 1) = {1};
Physical Curve("bottom", 11) = {1};
Physical Curve("right", 12) = {2};
Physical Curve("notch", 13) = {3, 4};
Physical Curve("top", 14) = {5};
Physical Curve("left", 15) = {6};
