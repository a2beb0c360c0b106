// FaceRenderer: OpenGL 4.5 core in an EGL surfaceless context (EGL_MESA_platform_surfaceless),
// rendering into a framebuffer object read back with glReadPixels.

#include <EGL/egl.h>
#include <EGL/eglext.h>
#define GL_GLEXT_PROTOTYPES 1
#include <GL/glcorearb.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <string>

#include <opencv2/core.hpp>

#include "mirrorcap/animation/render.h"

namespace mirrorcap {

using Eigen::Matrix3d;
using Eigen::Matrix4f;
using Eigen::Vector3d;
using Eigen::Vector4d;

namespace {

const char* kVertexShader = R"(#version 450 core
layout(location = 0) in vec3 a_position;
layout(location = 1) in vec3 a_normal;
layout(location = 2) in vec4 a_tangent;
layout(location = 3) in vec2 a_uv;
uniform mat4 u_view;        // model -> camera (x right, y down, z forward)
uniform mat4 u_projection;  // camera -> clip (flips y and z to OpenGL's eye frame)
out vec3 v_position;
out vec3 v_normal;
out vec4 v_tangent;
out vec2 v_uv;
void main() {
  vec4 p = u_view * vec4(a_position, 1.0);
  v_position = p.xyz;
  v_normal = mat3(u_view) * a_normal;
  v_tangent = vec4(mat3(u_view) * a_tangent.xyz, a_tangent.w);
  v_uv = a_uv;
  gl_Position = u_projection * p;
}
)";

const char* kFragmentShader = R"(#version 450 core
in vec3 v_position;
in vec3 v_normal;
in vec4 v_tangent;
in vec2 v_uv;
uniform sampler2D u_normal_a;
uniform sampler2D u_normal_b;
uniform float u_blend;
uniform int u_detail;       // 0 plain, 1 bump-mapped, 2 texture coordinates (u, v)
uniform vec3 u_light;       // unit, towards the light, camera frame
uniform vec3 u_albedo;
uniform float u_ambient;
uniform float u_diffuse;
out vec4 o_color;
void main() {
  if (u_detail == 2) { o_color = vec4(v_uv.x, 1.0 - v_uv.y, 0.0, 1.0); return; }
  vec3 N = normalize(v_normal);
  vec3 T = normalize(v_tangent.xyz - N * dot(N, v_tangent.xyz));
  vec3 B = cross(N, T) * v_tangent.w;
  if (dot(N, -v_position) < 0.0) { N = -N; B = -B; }  // the inside of an open mesh
  if (u_detail != 0) {
    vec3 t = mix(texture(u_normal_a, v_uv).rgb, texture(u_normal_b, v_uv).rgb, u_blend) * 2.0 - 1.0;
    N = normalize(t.x * T + t.y * B + t.z * N);
  }
  float lambert = max(dot(N, u_light), 0.0);
  vec3 c = u_albedo * (u_ambient + u_diffuse * lambert);
  o_color = vec4(pow(clamp(c, 0.0, 1.0), vec3(1.0 / 2.2)), 1.0);
}
)";

GLuint Compile(GLenum type, const char* src) {
  const GLuint s = glCreateShader(type);
  glShaderSource(s, 1, &src, nullptr);
  glCompileShader(s);
  GLint ok = 0;
  glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char log[2048];
    glGetShaderInfoLog(s, sizeof log, nullptr, log);
    throw std::runtime_error(std::string("renderer: shader does not compile: ") + log);
  }
  return s;
}

std::string EglError(const char* what) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "%s (EGL error 0x%x)", what, static_cast<unsigned>(eglGetError()));
  return buf;
}

}  // namespace

struct FaceRenderer::Impl {
  int width = 0, height = 0;
  EGLDisplay display = EGL_NO_DISPLAY;
  EGLContext context = EGL_NO_CONTEXT;
  GLuint fbo = 0, color_rb = 0, depth_rb = 0;
  GLuint uv_fbo = 0, uv_rb = 0, uv_depth_rb = 0;  // RG32F target of RenderUv, made when first used
  GLuint program = 0, vao = 0;
  GLuint vbo[4] = {0, 0, 0, 0};  // position, normal, tangent, uv
  GLuint ebo = 0;
  GLuint tex[2] = {0, 0};
  GLsizei index_count = 0;
  int vertex_count = 0;
  std::vector<float> scratch;

  void MakeCurrent() {
    if (eglGetCurrentContext() != context &&
        !eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, context))
      throw std::runtime_error(EglError("renderer: eglMakeCurrent failed"));
  }
};

FaceRenderer::FaceRenderer(int width, int height) : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  if (width <= 0 || height <= 0 || width > 8192 || height > 8192)
    throw std::runtime_error("renderer: bad image size " + std::to_string(width) + "x" + std::to_string(height));
  m.width = width;
  m.height = height;
  const char* client_ext = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
  if (!client_ext || !std::strstr(client_ext, "EGL_MESA_platform_surfaceless"))
    throw std::runtime_error("renderer: EGL has no surfaceless platform (EGL_MESA_platform_surfaceless; install libegl-mesa0)");
  auto get_display = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(eglGetProcAddress("eglGetPlatformDisplayEXT"));
  if (!get_display) throw std::runtime_error("renderer: eglGetPlatformDisplayEXT missing");
  m.display = get_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
  EGLint major = 0, minor = 0;
  if (m.display == EGL_NO_DISPLAY || !eglInitialize(m.display, &major, &minor))
    throw std::runtime_error(EglError("renderer: cannot initialise the EGL surfaceless display"));
  if (!eglBindAPI(EGL_OPENGL_API)) throw std::runtime_error(EglError("renderer: no desktop OpenGL in EGL"));
  const EGLint ctx_attribs[] = {EGL_CONTEXT_MAJOR_VERSION, 4, EGL_CONTEXT_MINOR_VERSION, 5,
                                EGL_CONTEXT_OPENGL_PROFILE_MASK, EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT,
                                EGL_NONE};
  m.context = eglCreateContext(m.display, EGL_NO_CONFIG_KHR, EGL_NO_CONTEXT, ctx_attribs);
  if (m.context == EGL_NO_CONTEXT)
    throw std::runtime_error(EglError("renderer: cannot create an OpenGL 4.5 core context"));
  m.MakeCurrent();

  glGenRenderbuffers(1, &m.color_rb);
  glBindRenderbuffer(GL_RENDERBUFFER, m.color_rb);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, width, height);
  glGenRenderbuffers(1, &m.depth_rb);
  glBindRenderbuffer(GL_RENDERBUFFER, m.depth_rb);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT24, width, height);
  glGenFramebuffers(1, &m.fbo);
  glBindFramebuffer(GL_FRAMEBUFFER, m.fbo);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, m.color_rb);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, m.depth_rb);
  if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE)
    throw std::runtime_error("renderer: the framebuffer is incomplete");

  const GLuint vs = Compile(GL_VERTEX_SHADER, kVertexShader);
  const GLuint fs = Compile(GL_FRAGMENT_SHADER, kFragmentShader);
  m.program = glCreateProgram();
  glAttachShader(m.program, vs);
  glAttachShader(m.program, fs);
  glLinkProgram(m.program);
  glDeleteShader(vs);
  glDeleteShader(fs);
  GLint ok = 0;
  glGetProgramiv(m.program, GL_LINK_STATUS, &ok);
  if (!ok) throw std::runtime_error("renderer: shader program does not link");

  glGenVertexArrays(1, &m.vao);
  glBindVertexArray(m.vao);
  glGenBuffers(4, m.vbo);
  glGenBuffers(1, &m.ebo);
  const int sizes[4] = {3, 3, 4, 2};
  for (int a = 0; a < 4; ++a) {
    glBindBuffer(GL_ARRAY_BUFFER, m.vbo[a]);
    glVertexAttribPointer(a, sizes[a], GL_FLOAT, GL_FALSE, 0, nullptr);
    glEnableVertexAttribArray(a);
  }
  glGenTextures(2, m.tex);
  const unsigned char flat[3] = {255, 128, 128};  // BGR of (0, 0, 1)
  for (GLuint t : m.tex) {
    glBindTexture(GL_TEXTURE_2D, t);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    glTexImage2D(GL_TEXTURE_2D, 0, GL_RGB8, 1, 1, 0, GL_BGR, GL_UNSIGNED_BYTE, flat);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  }
  glUseProgram(m.program);
  glUniform1i(glGetUniformLocation(m.program, "u_normal_a"), 0);
  glUniform1i(glGetUniformLocation(m.program, "u_normal_b"), 1);
  glEnable(GL_DEPTH_TEST);
  glViewport(0, 0, width, height);
}

FaceRenderer::~FaceRenderer() {
  Impl& m = *impl_;
  if (m.display == EGL_NO_DISPLAY) return;
  if (m.context != EGL_NO_CONTEXT) {
    if (eglMakeCurrent(m.display, EGL_NO_SURFACE, EGL_NO_SURFACE, m.context)) {
      glDeleteTextures(2, m.tex);
      glDeleteBuffers(4, m.vbo);
      glDeleteBuffers(1, &m.ebo);
      glDeleteVertexArrays(1, &m.vao);
      glDeleteProgram(m.program);
      glDeleteFramebuffers(1, &m.fbo);
      glDeleteRenderbuffers(1, &m.color_rb);
      glDeleteRenderbuffers(1, &m.depth_rb);
      if (m.uv_fbo) {
        glDeleteFramebuffers(1, &m.uv_fbo);
        glDeleteRenderbuffers(1, &m.uv_rb);
        glDeleteRenderbuffers(1, &m.uv_depth_rb);
      }
    }
    eglMakeCurrent(m.display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    eglDestroyContext(m.display, m.context);
  }
  eglTerminate(m.display);
}

int FaceRenderer::width() const { return impl_->width; }
int FaceRenderer::height() const { return impl_->height; }

std::string FaceRenderer::Description() const {
  impl_->MakeCurrent();
  const auto* r = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
  const auto* v = reinterpret_cast<const char*>(glGetString(GL_VERSION));
  return std::string(r ? r : "?") + ", OpenGL " + (v ? v : "?");
}

void FaceRenderer::SetMesh(const Mesh& mesh) {
  Impl& m = *impl_;
  m.MakeCurrent();
  glBindVertexArray(m.vao);
  std::vector<float> uv(2 * mesh.vertex_count(), 0.f);
  if (mesh.has_uvs())
    for (int v = 0; v < mesh.vertex_count(); ++v) {
      uv[2 * v] = static_cast<float>(mesh.uvs[v].x());
      uv[2 * v + 1] = static_cast<float>(1.0 - mesh.uvs[v].y());  // row 0 of the image is t = 0
    }
  glBindBuffer(GL_ARRAY_BUFFER, m.vbo[3]);
  glBufferData(GL_ARRAY_BUFFER, uv.size() * sizeof(float), uv.data(), GL_STATIC_DRAW);
  const int sizes[3] = {3, 3, 4};
  for (int a = 0; a < 3; ++a) {
    glBindBuffer(GL_ARRAY_BUFFER, m.vbo[a]);
    glBufferData(GL_ARRAY_BUFFER, sizes[a] * mesh.vertex_count() * sizeof(float), nullptr, GL_DYNAMIC_DRAW);
  }
  std::vector<GLuint> idx;
  idx.reserve(mesh.triangles.size() * 3);
  for (const auto& t : mesh.triangles)
    for (int c = 0; c < 3; ++c) idx.push_back(static_cast<GLuint>(t[c]));
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, m.ebo);
  glBufferData(GL_ELEMENT_ARRAY_BUFFER, idx.size() * sizeof(GLuint), idx.data(), GL_STATIC_DRAW);
  m.index_count = static_cast<GLsizei>(idx.size());
  m.vertex_count = mesh.vertex_count();
}

void FaceRenderer::SetNormalMaps(const cv::Mat& a, const cv::Mat& b) {
  Impl& m = *impl_;
  m.MakeCurrent();
  const cv::Mat* maps[2] = {&a, &b};
  for (int i = 0; i < 2; ++i) {
    cv::Mat img = *maps[i];
    if (img.empty()) continue;
    if (img.type() != CV_8UC3) throw std::runtime_error("renderer: normal maps must be 8-bit, 3 channels");
    if (!img.isContinuous()) img = img.clone();
    glActiveTexture(GL_TEXTURE0 + i);
    glBindTexture(GL_TEXTURE_2D, m.tex[i]);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    glTexImage2D(GL_TEXTURE_2D, 0, GL_RGB8, img.cols, img.rows, 0, GL_BGR, GL_UNSIGNED_BYTE, img.data);
    glGenerateMipmap(GL_TEXTURE_2D);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR_MIPMAP_LINEAR);
  }
  glActiveTexture(GL_TEXTURE0);
}

RenderView FrameMesh(const std::vector<Vector3d>& positions, const Matrix3d& capture_R, double vfov_deg,
                     double aspect) {
  RenderView view;
  view.R = capture_R;
  view.vfov_deg = vfov_deg;
  if (positions.empty()) return view;
  Vector3d lo = positions[0], hi = positions[0];
  for (const Vector3d& p : positions) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const Vector3d c = (lo + hi) / 2;
  // Extent of the mesh in the camera's axes, then the distance that fits it with a margin.
  double ex = 0, ey = 0, ez = 0;
  for (const Vector3d& p : positions) {
    const Vector3d q = capture_R * (p - c);
    ex = std::max(ex, std::abs(q.x()));
    ey = std::max(ey, std::abs(q.y()));
    ez = std::max(ez, std::abs(q.z()));
  }
  const double t = std::tan(vfov_deg * M_PI / 360);
  const double dist = 1.08 * std::max(ey / t, ex / (t * aspect)) + ez;
  view.centre = c - dist * (capture_R.transpose() * Vector3d::UnitZ());
  view.near_plane = std::max(1e-3 * dist, dist - 3 * ez);
  view.far_plane = dist + 3 * ez + 1;
  return view;
}

void FaceRenderer::Draw(const std::vector<Vector3d>& positions, const std::vector<Vector3d>& normals,
                        const std::vector<Vector4d>& tangents, const RenderView& view,
                        const ShadingOptions& shading, int mode, double blend) {
  Impl& m = *impl_;
  if (static_cast<int>(positions.size()) != m.vertex_count || normals.size() != positions.size() ||
      tangents.size() != positions.size())
    throw std::runtime_error("renderer: vertex data does not match the mesh");
  m.MakeCurrent();
  glBindVertexArray(m.vao);
  auto upload = [&](GLuint vbo, int dim, auto&& get) {
    m.scratch.resize(static_cast<size_t>(dim) * m.vertex_count);
    for (int v = 0; v < m.vertex_count; ++v)
      for (int d = 0; d < dim; ++d) m.scratch[dim * v + d] = static_cast<float>(get(v, d));
    glBindBuffer(GL_ARRAY_BUFFER, vbo);
    glBufferSubData(GL_ARRAY_BUFFER, 0, m.scratch.size() * sizeof(float), m.scratch.data());
  };
  upload(m.vbo[0], 3, [&](int v, int d) { return positions[v][d]; });
  upload(m.vbo[1], 3, [&](int v, int d) { return normals[v][d]; });
  upload(m.vbo[2], 4, [&](int v, int d) { return tangents[v][d]; });

  Matrix4f V = Matrix4f::Identity();
  V.topLeftCorner<3, 3>() = view.R.cast<float>();
  V.topRightCorner<3, 1>() = (-view.R * view.centre).cast<float>();
  const double f = 1 / std::tan(view.vfov_deg * M_PI / 360), aspect = double(m.width) / m.height;
  const double n = view.near_plane, fa = view.far_plane;
  // Camera frame (y down, z forward) -> OpenGL eye frame (y up, z backward) -> clip.
  Matrix4f P = Matrix4f::Zero();
  P(0, 0) = static_cast<float>(f / aspect);
  P(1, 1) = static_cast<float>(-f);
  P(2, 2) = static_cast<float>((fa + n) / (fa - n));
  P(2, 3) = static_cast<float>(-2 * fa * n / (fa - n));
  P(3, 2) = 1;
  glUseProgram(m.program);
  glUniformMatrix4fv(glGetUniformLocation(m.program, "u_view"), 1, GL_FALSE, V.data());
  glUniformMatrix4fv(glGetUniformLocation(m.program, "u_projection"), 1, GL_FALSE, P.data());
  const Vector3d L = shading.light_dir.norm() > 0 ? shading.light_dir.normalized() : Vector3d(0, 0, -1);
  glUniform3f(glGetUniformLocation(m.program, "u_light"), L.x(), L.y(), L.z());
  glUniform3f(glGetUniformLocation(m.program, "u_albedo"), shading.albedo.x(), shading.albedo.y(), shading.albedo.z());
  glUniform1f(glGetUniformLocation(m.program, "u_ambient"), static_cast<float>(shading.ambient));
  glUniform1f(glGetUniformLocation(m.program, "u_diffuse"), static_cast<float>(shading.diffuse));
  glUniform1f(glGetUniformLocation(m.program, "u_blend"), static_cast<float>(blend));
  glUniform1i(glGetUniformLocation(m.program, "u_detail"), mode);
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_2D, m.tex[0]);
  glActiveTexture(GL_TEXTURE1);
  glBindTexture(GL_TEXTURE_2D, m.tex[1]);
  glActiveTexture(GL_TEXTURE0);

  if (mode == 2)
    glClearColor(-1.f, -1.f, 0.f, 1.f);
  else
    glClearColor(static_cast<float>(shading.background.x()), static_cast<float>(shading.background.y()),
                 static_cast<float>(shading.background.z()), 1.f);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  glDrawElements(GL_TRIANGLES, m.index_count, GL_UNSIGNED_INT, nullptr);
}

cv::Mat FaceRenderer::Render(const std::vector<Vector3d>& positions, const std::vector<Vector3d>& normals,
                             const std::vector<Vector4d>& tangents, const RenderView& view,
                             const ShadingOptions& shading, bool detail, double blend) {
  Impl& m = *impl_;
  m.MakeCurrent();
  glBindFramebuffer(GL_FRAMEBUFFER, m.fbo);
  Draw(positions, normals, tangents, view, shading, detail ? 1 : 0, blend);
  cv::Mat img(m.height, m.width, CV_8UC3);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, m.width, m.height, GL_BGR, GL_UNSIGNED_BYTE, img.data);
  if (glGetError() != GL_NO_ERROR) throw std::runtime_error("renderer: OpenGL error while rendering");
  cv::flip(img, img, 0);  // OpenGL's row 0 is the bottom
  return img;
}

}  // namespace mirrorcap

namespace mirrorcap {

cv::Mat FaceRenderer::RenderUv(const std::vector<Vector3d>& positions, const RenderView& view) {
  Impl& m = *impl_;
  m.MakeCurrent();
  if (!m.uv_fbo) {
    glGenRenderbuffers(1, &m.uv_rb);
    glBindRenderbuffer(GL_RENDERBUFFER, m.uv_rb);
    glRenderbufferStorage(GL_RENDERBUFFER, GL_RG32F, m.width, m.height);
    glGenRenderbuffers(1, &m.uv_depth_rb);
    glBindRenderbuffer(GL_RENDERBUFFER, m.uv_depth_rb);
    glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT24, m.width, m.height);
    glGenFramebuffers(1, &m.uv_fbo);
    glBindFramebuffer(GL_FRAMEBUFFER, m.uv_fbo);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, m.uv_rb);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, m.uv_depth_rb);
    if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE)
      throw std::runtime_error("renderer: the float framebuffer is incomplete");
  }
  glBindFramebuffer(GL_FRAMEBUFFER, m.uv_fbo);
  const std::vector<Vector3d> normals(positions.size(), Vector3d(0, 0, 1));
  const std::vector<Vector4d> tangents(positions.size(), Vector4d(1, 0, 0, 1));
  Draw(positions, normals, tangents, view, ShadingOptions{}, 2, 0);
  cv::Mat uv(m.height, m.width, CV_32FC2);
  glPixelStorei(GL_PACK_ALIGNMENT, 4);
  glReadPixels(0, 0, m.width, m.height, GL_RG, GL_FLOAT, uv.data);
  if (glGetError() != GL_NO_ERROR) throw std::runtime_error("renderer: OpenGL error while rendering UVs");
  cv::flip(uv, uv, 0);
  return uv;
}

}  // namespace mirrorcap
