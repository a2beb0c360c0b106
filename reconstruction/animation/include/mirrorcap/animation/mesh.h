#pragma once
// Triangle meshes with texture coordinates for the animated face (docs/animation.md).
//
// A mesh keeps its file's vertex order: vertex i < source_vertex_count is the file's vertex i
// (OBJ `v` lines, PLY vertex elements, 0-based), which is what marker maps and feature files
// index. A file vertex that carries different UVs on different faces (a UV seam) gets extra
// copies at the end; source_index[j] names the file vertex copy j stands for. Every copy has
// the same position in every frame (deformations are functions of position), and normals and
// tangents are accumulated over the copies of a vertex, so seams do not show.
// Thread-safety: value types, reentrant functions.

#include <array>
#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace mirrorcap {

struct Mesh {
  std::vector<Eigen::Vector3d> positions;   // model units (the generic face: mm)
  std::vector<Eigen::Vector2d> uvs;         // per vertex, OBJ convention (v up); may be empty
  std::vector<std::array<int, 3>> triangles;
  std::vector<int> source_index;            // per vertex: the file vertex it copies
  int source_vertex_count = 0;              // vertices of the file

  int vertex_count() const { return static_cast<int>(positions.size()); }
  bool has_uvs() const { return !uvs.empty(); }
};

// Reads .obj (tinyobjloader; polygons fan-triangulated) or .ply (Assimp). With require_uvs a
// mesh without texture coordinates is refused. InputError naming the file: missing,
// unreadable, unknown extension, no triangles, no UVs, a face naming a missing vertex.
Mesh LoadMesh(const std::filesystem::path& path, bool require_uvs = true);

// Writes an OBJ (v = the file vertices, vt = one per mesh vertex, f v/vt), atomically.
void SaveMeshObj(const std::filesystem::path& path, const Mesh& mesh,
                 const std::string& comment = "");

// Unit vertex normals of `positions` (one per mesh vertex), area-weighted face normals summed
// over every copy of a file vertex; the triangles' winding gives the side (counter-clockwise
// seen from the front = outward).
std::vector<Eigen::Vector3d> VertexNormals(const Mesh& mesh,
                                           const std::vector<Eigen::Vector3d>& positions);

// Per-vertex tangent frames (the paper's Fig. 6): xyz = unit U (direction of increasing u,
// Gram-Schmidt against the normal), w = +1 or -1 so that V = w * (N x U) points along
// increasing v. glTF's TANGENT semantics.
std::vector<Eigen::Vector4d> VertexTangents(const Mesh& mesh,
                                            const std::vector<Eigen::Vector3d>& positions,
                                            const std::vector<Eigen::Vector3d>& normals);

}  // namespace mirrorcap
