// The RGB hybrid BRDF (brdfx.model.hybrid): the ABC lobe of mx_abc_bsdf.glsl times exp(g_k) per channel k, as a
// MaterialX genglsl closure, the implementation of ND_abc_hybrid_bsdf (converters/mtlx/abc_hybrid_bsdf_defs.mtlx).
//
//   f_k(l, v) = f_ABC,k(l, v) exp(g_k),   g_k = sum_(a, b = 0..6) c_ab[k] T_a(x_h) T_b(x_d)
//
// T_a the Chebyshev polynomials; x_h, x_d the features s = sin(theta_h) = |n x H| / |H| and d = cos(theta_d) =
// v.H / |H| (H = l + v), each clamped to its trained range (lo, hi) and mapped to 2 (u - lo) / (hi - lo) - 1;
// with an angle limit T (degrees, > 0) the features are first limited to the measured domain
// theta_h + theta_d <= T: s' = min(s, sin T), d' = max(d, cos T sqrt(1 - s'^2) + sin T s')
// (brdfx.model.hybrid.within_domain).
// c_ab is the vector3 input c<a><b> (R, G, B: one coefficient per channel); a hybrid of lower degrees has zeros
// in the rest, so every degree up to 6 in each feature is exact. Direct light evaluates f exactly
// (mx_abc_eval times exp(g)); the environment is integrated by two estimators over the same Fibonacci points:
// the lobe by mx_abc_lobe_sample (the ABC lobe's own density, each sample weighted by exp(g) at its half vector)
// and the diffuse term kd / pi exp(g), which exp(g) makes direction dependent, by cosine-weighted directions.
// The tests compile this file unchanged with a C++ harness (tests/test_mtlx_hybrid.py) and compare it with
// brdfx.model.hybrid.evaluate and the hybrid's directional albedo.

#ifndef MX_ABC_HYBRID_BSDF_GLSL
#define MX_ABC_HYBRID_BSDF_GLSL

#include "mx_abc_bsdf.glsl"

#define MX_ABC_HYBRID_TERMS 7

// T_0(x) .. T_6(x) of x = 2 (clamp(u, lo, hi) - lo) / (hi - lo) - 1 into T.
void mx_abc_hybrid_chebyshev(float u, vec2 range, inout float T[MX_ABC_HYBRID_TERMS])
{
    float x = 2.0 * (clamp(u, range.x, range.y) - range.x) / (range.y - range.x) - 1.0;
    T[0] = 1.0;
    T[1] = x;
    for (int a = 2; a < MX_ABC_HYBRID_TERMS; a++)
    {
        T[a] = 2.0 * x * T[a - 1] - T[a - 2];
    }
}

// exp(g) per channel at the features (sin(theta_h), cos(theta_d)); c[7 a + b] = c_ab.
vec3 mx_abc_hybrid_factor(float sinThetaH, float cosThetaD, vec2 range_h, vec2 range_d, float angle_limit,
                          vec3 c[MX_ABC_HYBRID_TERMS * MX_ABC_HYBRID_TERMS])
{
    if (angle_limit > 0.0)
    {
        // the measured domain theta_h + theta_d <= angle_limit: theta_h to the limit, then theta_d to the rest
        float t = angle_limit * (M_PI / 180.0);
        sinThetaH = min(sinThetaH, sin(t));
        cosThetaD = max(cosThetaD, cos(t) * sqrt(max(1.0 - sinThetaH * sinThetaH, 0.0)) + sin(t) * sinThetaH);
    }
    float Th[MX_ABC_HYBRID_TERMS];
    float Td[MX_ABC_HYBRID_TERMS];
    mx_abc_hybrid_chebyshev(sinThetaH, range_h, Th);
    mx_abc_hybrid_chebyshev(cosThetaD, range_d, Td);
    vec3 g = vec3(0.0);
    for (int a = 0; a < MX_ABC_HYBRID_TERMS; a++)
    {
        vec3 row = vec3(0.0);
        for (int b = 0; b < MX_ABC_HYBRID_TERMS; b++)
        {
            row += c[MX_ABC_HYBRID_TERMS * a + b] * Td[b];
        }
        g += row * Th[a];
    }
    return vec3(exp(g.x), exp(g.y), exp(g.z));
}

// f (1/sr) for unit N, L, V: the ABC model times exp(g); 0 below the horizon.
vec3 mx_abc_hybrid_eval(vec3 N, vec3 L, vec3 V, vec3 kd, vec3 A, float B, float C, float eta, float k, vec2 range_h,
                        vec2 range_d, float angle_limit, vec3 c[MX_ABC_HYBRID_TERMS * MX_ABC_HYBRID_TERMS])
{
    vec3 H = L + V;
    float lenH = max(length(H), 1e-30);
    float sinThetaH = length(cross(N, H)) / lenH;
    float cosThetaD = dot(V, H) / lenH;
    return mx_abc_eval(N, L, V, kd, A, B, C, eta, k) *
           mx_abc_hybrid_factor(sinThetaH, cosThetaD, range_h, range_d, angle_limit, c);
}

// Environment light reflected by the hybrid (module comment): kd times the cosine-weighted mean of exp(g) L_env,
// plus the lobe samples of mx_abc_lobe_sample weighted by exp(g). Under a uniform environment this is the
// hybrid's directional albedo.
vec3 mx_abc_hybrid_environment(vec3 N, vec3 V, vec3 kd, vec3 A, float B, float C, float eta, float k, vec2 range_h,
                               vec2 range_d, float angle_limit, vec3 c[MX_ABC_HYBRID_TERMS * MX_ABC_HYBRID_TERMS])
{
    AbcFrame f = mx_abc_frame(N, V);
    float I = mx_abc_lobe_integral(B, C);
    int samples = $envRadianceSamples;
    vec3 lobe = vec3(0.0);
    vec3 diffuse = vec3(0.0);
    for (int i = 0; i < samples; i++)
    {
        vec2 Xi = mx_spherical_fibonacci(i, samples);
        AbcLobeSample s = mx_abc_lobe_sample(Xi, samples, f, B, C, eta, I);
        if (s.weight > 0.0)
        {
            lobe += mx_latlong_map_lookup(s.L, $envMatrix, s.lod, $envRadiance) *
                    mx_abc_hybrid_factor(s.sinThetaH, s.VdotH, range_h, range_d, angle_limit, c) * s.weight;
        }
        // the diffuse term: l with density (n.l) / pi, so each sample weighs kd exp(g)
        float r = sqrt(Xi.x);
        float phi = 2.0 * M_PI * Xi.y;
        vec3 Lt = vec3(r * cos(phi), r * sin(phi), sqrt(max(1.0 - Xi.x, 0.0)));
        vec3 H = Lt + f.Vt;
        float lenH = max(length(H), 1e-30);
        vec3 Lw = f.X * Lt.x + f.Y * Lt.y + f.N * Lt.z;
        float lod = mx_latlong_compute_lod(Lw, max(Lt.z / M_PI, 1e-6), float($envRadianceMips - 1), samples);
        float sinThetaH = sqrt(H.x * H.x + H.y * H.y) / lenH;
        diffuse += mx_latlong_map_lookup(Lw, $envMatrix, lod, $envRadiance) *
                   mx_abc_hybrid_factor(sinThetaH, dot(f.Vt, H) / lenH, range_h, range_d, angle_limit, c);
    }
    if (samples == 0)
    {
        return vec3(0.0);
    }
    return (kd * diffuse + A * lobe * (8.0 * M_PI * I * k / f.NdotV)) * ($envLightIntensity / float(samples));
}

void mx_abc_hybrid_bsdf(ClosureData closureData, vec3 kd, vec3 A, float B, float C, float eta, float k, vec2 range_h,
                        vec2 range_d, float angle_limit,
                        vec3 c00, vec3 c01, vec3 c02, vec3 c03, vec3 c04, vec3 c05, vec3 c06,
                        vec3 c10, vec3 c11, vec3 c12, vec3 c13, vec3 c14, vec3 c15, vec3 c16,
                        vec3 c20, vec3 c21, vec3 c22, vec3 c23, vec3 c24, vec3 c25, vec3 c26,
                        vec3 c30, vec3 c31, vec3 c32, vec3 c33, vec3 c34, vec3 c35, vec3 c36,
                        vec3 c40, vec3 c41, vec3 c42, vec3 c43, vec3 c44, vec3 c45, vec3 c46,
                        vec3 c50, vec3 c51, vec3 c52, vec3 c53, vec3 c54, vec3 c55, vec3 c56,
                        vec3 c60, vec3 c61, vec3 c62, vec3 c63, vec3 c64, vec3 c65, vec3 c66,
                        vec3 N, inout BSDF bsdf)
{
    vec3 c[MX_ABC_HYBRID_TERMS * MX_ABC_HYBRID_TERMS];
    c[0] = c00; c[1] = c01; c[2] = c02; c[3] = c03; c[4] = c04; c[5] = c05; c[6] = c06;
    c[7] = c10; c[8] = c11; c[9] = c12; c[10] = c13; c[11] = c14; c[12] = c15; c[13] = c16;
    c[14] = c20; c[15] = c21; c[16] = c22; c[17] = c23; c[18] = c24; c[19] = c25; c[20] = c26;
    c[21] = c30; c[22] = c31; c[23] = c32; c[24] = c33; c[25] = c34; c[26] = c35; c[27] = c36;
    c[28] = c40; c[29] = c41; c[30] = c42; c[31] = c43; c[32] = c44; c[33] = c45; c[34] = c46;
    c[35] = c50; c[36] = c51; c[37] = c52; c[38] = c53; c[39] = c54; c[40] = c55; c[41] = c56;
    c[42] = c60; c[43] = c61; c[44] = c62; c[45] = c63; c[46] = c64; c[47] = c65; c[48] = c66;
    vec3 V = closureData.V;
    vec3 L = closureData.L;
    bsdf.throughput = vec3(0.0);
    if (closureData.closureType == CLOSURE_TYPE_REFLECTION)
    {
        bsdf.response = mx_abc_hybrid_eval(N, L, V, kd, A, B, C, eta, k, range_h, range_d, angle_limit, c) *
                        max(dot(N, L), 0.0) * closureData.occlusion;
    }
    else if (closureData.closureType == CLOSURE_TYPE_INDIRECT)
    {
        bsdf.response = mx_abc_hybrid_environment(N, V, kd, A, B, C, eta, k, range_h, range_d, angle_limit, c);
    }
}

#endif // MX_ABC_HYBRID_BSDF_GLSL
