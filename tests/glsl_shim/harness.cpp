// Evaluates converters/glsl/mx_abc_bsdf.glsl (included unchanged) on directions read from stdin.
// Input: "kd_r kd_g kd_b A_r A_g A_b B C eta k", then lines "Lx Ly Lz Vx Vy Vz" (n = +z).
// Output per line: mx_abc_eval f (3 values, 1/sr), the reflection closure's response (3 values) and the
// indirect closure's response to the shim's uniform white environment at V (3 values: the directional albedo).
// An optional argument sets the environment sample count ($envRadianceSamples).
#include <cstdio>
#include <cstdlib>
#include "glsl.hpp"
#include "mx_abc_bsdf.glsl"

int main(int argc, char** argv) {
    if (argc > 1) $envRadianceSamples = std::atoi(argv[1]);
    float p[10];
    for (float& x : p) if (std::scanf("%f", &x) != 1) return 2;
    vec3 kd(p[0], p[1], p[2]), A(p[3], p[4], p[5]), N(0.f, 0.f, 1.f);
    float l[3], v[3];
    while (std::scanf("%f %f %f %f %f %f", &l[0], &l[1], &l[2], &v[0], &v[1], &v[2]) == 6) {
        vec3 L(l[0], l[1], l[2]), V(v[0], v[1], v[2]);
        vec3 f = mx_abc_eval(N, L, V, kd, A, p[6], p[7], p[8], p[9]);
        ClosureData cd{CLOSURE_TYPE_REFLECTION, L, V, N, vec3(0.f), 1.f};
        BSDFData out{vec3(0.f), vec3(1.f)};
        mx_abc_bsdf(cd, kd, A, p[6], p[7], p[8], p[9], N, out);
        ClosureData ci{CLOSURE_TYPE_INDIRECT, L, V, N, vec3(0.f), 1.f};
        BSDFData env{vec3(0.f), vec3(1.f)};
        mx_abc_bsdf(ci, kd, A, p[6], p[7], p[8], p[9], N, env);
        std::printf("%.9g %.9g %.9g %.9g %.9g %.9g %.9g %.9g %.9g\n", f.x, f.y, f.z, out.response.x, out.response.y,
                    out.response.z, env.response.x, env.response.y, env.response.z);
    }
    return 0;
}
