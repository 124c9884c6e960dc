// 2D reservoir section 1000 m x 200 m with an inclined low-permeability fault strip and an elliptic
// high-permeability inclusion. Regions (physical surfaces): 1 "matrix", 2 "fault", 3 "inclusion".
// Boundary (physical curves): 11 "bottom" (y=0), 12 "right" (x=1000, injector side), 13 "top"
// (y=200), 14 "left" (x=0, producer side). Mesh size lc (default 20 m; gmsh -setnumber lc 10).
SetFactory("OpenCASCADE");
If (!Exists(lc))
  lc = 20.0;
EndIf
Rectangle(1) = {0, 0, 0, 1000, 200};
// fault: a 12 m wide strip from (430, 0) to (570, 200)
Point(101) = {424, 0, 0};
Point(102) = {436, 0, 0};
Point(103) = {576, 200, 0};
Point(104) = {564, 200, 0};
Line(101) = {101, 102};
Line(102) = {102, 103};
Line(103) = {103, 104};
Line(104) = {104, 101};
Curve Loop(101) = {101, 102, 103, 104};
Plane Surface(2) = {101};
Disk(3) = {780, 100, 0, 90, 40};
BooleanFragments{ Surface{1}; Delete; }{ Surface{2, 3}; Delete; }
// after fragmenting: identify the pieces by their centres of mass
all() = Surface{:};
fault() = Surface In BoundingBox{420, -1, -1, 580, 201, 1};
incl() = Surface In BoundingBox{689, 59, -1, 871, 141, 1};
matrix() = all();
matrix() -= fault();
matrix() -= incl();
Physical Surface("matrix", 1) = {matrix()};
Physical Surface("fault", 2) = {fault()};
Physical Surface("inclusion", 3) = {incl()};
Physical Curve("bottom", 11) = Curve In BoundingBox{-1, -1, -1, 1001, 1, 1};
Physical Curve("right", 12) = Curve In BoundingBox{999, -1, -1, 1001, 201, 1};
Physical Curve("top", 13) = Curve In BoundingBox{-1, 199, -1, 1001, 201, 1};
Physical Curve("left", 14) = Curve In BoundingBox{-1, -1, -1, 1, 201, 1};
MeshSize{:} = lc;
