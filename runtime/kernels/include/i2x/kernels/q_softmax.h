// Integer softmax over the last axis with a mask, the scalar reference of the
// fixed-point path. Per row of int8 / int16 logits x (scale s):
//   max over the kept keys; d_i = max - x_i >= 0;
//   t_i = multiply_by_quantized_multiplier(d_i, to_arg): d_i * s in Q4.12;
//   e_i = q_exp_neg_q4_12(t_i), exp(-d_i * s) in Q0.31 (0 for masked keys);
//   S = sum e_i exactly (int64, so any order gives the same bits);
//   y_i = e_i * 32767 / S through a per-row reciprocal (q_softmax_row).
// The output is int16 with scale 1 / 32767 (32767 stands for 1.0). A row
// whose keys are all masked gives uniform weights, as the float graph's
// additive (mask - 1) * 1e9 bias does (every score becomes the same -1e9).
#pragma once

#include <cstdint>

#include "i2x/kernels/q_fixedpoint.h"

namespace i2x::kernels {

// kQExpHigh[h] = round(2^31 * exp(-h / 16)), kQExpLow[l] = round(2^31 *
// exp(-l / 4096)), correctly rounded (computed with 50 digits), 1.0 stored
// as INT32_MAX. The test checks every entry against exp.
inline constexpr int32_t kQExpHigh[256] = {
    2147483647, 2017374191, 1895147668, 1780326475, 1672461947, 1571132600, 1475942488, 1386519653,
    1302514674, 1223599299, 1149465165, 1079822591, 1014399448, 952940092,  895204371,  840966680,
    790015084,  742150490,  697185865,  654945509,  615264366,  577987383,  542968898,  510072075,
    479168370,  450137026,  422864603,  397244531,  373176702,  350567069,  329327284,  309374352,
    290630308,  273021908,  256480346,  240940988,  226343111,  212629675,  199747095,  187645030,
    176276192,  165596158,  155563194,  146138096,  137284037,  128966417,  121152737,  113812464,
    106916915,  100439147,  94353846,   88637236,   83266977,   78222086,   73482850,   69030749,
    64848387,   60919422,   57228501,   53761201,   50503975,   47444094,   44569601,   41869266,
    39332535,   36949497,   34710840,   32607817,   30632209,   28776297,   27032830,   25394993,
    23856388,   22411003,   21053189,   19777641,   18579374,   17453707,   16396240,   15402842,
    14469631,   13592960,   12769405,   11995745,   11268960,   10586208,   9944822,    9342296,
    8776275,    8244547,    7745035,    7275787,    6834970,    6420860,    6031840,    5666389,
    5323080,    5000571,    4697601,    4412988,    4145619,    3894448,    3658496,    3436839,
    3228611,    3032999,    2849239,    2676613,    2514445,    2362102,    2218990,    2084548,
    1958252,    1839607,    1728151,    1623448,    1525088,    1432687,    1345885,    1264342,
    1187740,    1115778,    1048177,    984671,     925013,     868969,     816321,     766862,
    720401,     676754,     635751,     597233,     561048,     527056,     495124,     465126,
    436945,     410472,     385603,     362240,     340293,     319676,     300308,     282113,
    265021,     248964,     233880,     219710,     206398,     193893,     182146,     171110,
    160743,     151004,     141855,     133261,     125187,     117602,     110477,     103784,
    97496,      91589,      86040,      80827,      75930,      71329,      67008,      62948,
    59134,      55551,      52186,      49024,      46054,      43263,      40642,      38180,
    35867,      33694,      31652,      29734,      27933,      26241,      24651,      23157,
    21754,      20436,      19198,      18035,      16942,      15916,      14951,      14046,
    13195,      12395,      11644,      10939,      10276,      9653,       9069,       8519,
    8003,       7518,       7063,       6635,       6233,       5855,       5500,       5167,
    4854,       4560,       4284,       4024,       3780,       3551,       3336,       3134,
    2944,       2766,       2598,       2441,       2293,       2154,       2023,       1901,
    1786,       1678,       1576,       1480,       1391,       1306,       1227,       1153,
    1083,       1017,       956,        898,        844,        792,        744,        699,
    657,        617,        580,        545,        512,        481,        451,        424,
    398,        374,        352,        330,        310,        292,        274,        257,
};
inline constexpr int32_t kQExpLow[256] = {
    2147483647, 2146959424, 2146435328, 2145911360, 2145387520, 2144863807, 2144340223, 2143816766,
    2143293437, 2142770236, 2142247163, 2141724217, 2141201399, 2140678709, 2140156146, 2139633710,
    2139111403, 2138589222, 2138067170, 2137545244, 2137023446, 2136501776, 2135980233, 2135458817,
    2134937528, 2134416367, 2133895333, 2133374426, 2132853646, 2132332993, 2131812468, 2131292069,
    2130771798, 2130251653, 2129731636, 2129211745, 2128691982, 2128172345, 2127652835, 2127133452,
    2126614195, 2126095066, 2125576063, 2125057187, 2124538438, 2124019815, 2123501318, 2122982949,
    2122464706, 2121946589, 2121428599, 2120910735, 2120392998, 2119875387, 2119357903, 2118840544,
    2118323312, 2117806207, 2117289227, 2116772374, 2116255647, 2115739046, 2115222571, 2114706223,
    2114190000, 2113673903, 2113157933, 2112642088, 2112126369, 2111610776, 2111095309, 2110579968,
    2110064753, 2109549663, 2109034699, 2108519861, 2108005148, 2107490561, 2106976100, 2106461764,
    2105947554, 2105433470, 2104919511, 2104405677, 2103891969, 2103378386, 2102864929, 2102351596,
    2101838390, 2101325308, 2100812352, 2100299521, 2099786815, 2099274234, 2098761779, 2098249448,
    2097737243, 2097225163, 2096713207, 2096201377, 2095689671, 2095178091, 2094666635, 2094155304,
    2093644098, 2093133017, 2092622061, 2092111229, 2091600522, 2091089940, 2090579482, 2090069149,
    2089558940, 2089048856, 2088538897, 2088029062, 2087519352, 2087009765, 2086500304, 2085990967,
    2085481754, 2084972665, 2084463700, 2083954860, 2083446144, 2082937553, 2082429085, 2081920742,
    2081412522, 2080904427, 2080396456, 2079888608, 2079380885, 2078873286, 2078365810, 2077858458,
    2077351231, 2076844127, 2076337147, 2075830290, 2075323558, 2074816949, 2074310463, 2073804102,
    2073297864, 2072791749, 2072285758, 2071779891, 2071274147, 2070768527, 2070263030, 2069757656,
    2069252406, 2068747279, 2068242275, 2067737395, 2067232638, 2066728004, 2066223493, 2065719106,
    2065214841, 2064710700, 2064206682, 2063702787, 2063199014, 2062695365, 2062191839, 2061688436,
    2061185155, 2060681998, 2060178963, 2059676051, 2059173262, 2058670595, 2058168051, 2057665630,
    2057163332, 2056661156, 2056159103, 2055657172, 2055155364, 2054653678, 2054152115, 2053650674,
    2053149356, 2052648160, 2052147086, 2051646135, 2051145306, 2050644599, 2050144015, 2049643552,
    2049143212, 2048642994, 2048142898, 2047642924, 2047143072, 2046643343, 2046143735, 2045644249,
    2045144885, 2044645643, 2044146523, 2043647525, 2043148648, 2042649893, 2042151260, 2041652749,
    2041154360, 2040656092, 2040157946, 2039659921, 2039162018, 2038664236, 2038166576, 2037669038,
    2037171621, 2036674325, 2036177151, 2035680098, 2035183166, 2034686356, 2034189667, 2033693099,
    2033196653, 2032700328, 2032204124, 2031708041, 2031212079, 2030716238, 2030220518, 2029724919,
    2029229441, 2028734084, 2028238848, 2027743733, 2027248739, 2026753866, 2026259113, 2025764481,
    2025269970, 2024775580, 2024281310, 2023787162, 2023293133, 2022799225, 2022305438, 2021811772,
    2021318225, 2020824800, 2020331495, 2019838310, 2019345245, 2018852301, 2018359478, 2017866774,
};

// exp(-t / 4096) in Q0.31 for t in [0, 2^16): t = 256 h + l,
// SRDHM(kQExpHigh[h], kQExpLow[l]) (one rounding, ties up); within 2 units
// of 2^31 exp(-t / 4096) (tested over every t). t >= 2^16 (an argument
// beyond 16, exp below 1.2e-7) gives 0; t < 0 is taken as 0.
inline int32_t q_exp_neg_q4_12(int32_t t) {
  if (t >= 65536) return 0;
  if (t < 0) t = 0;
  return saturating_rounding_doubling_high_mul(kQExpHigh[t >> 8], kQExpLow[t & 255]);
}

// The most keys a softmax row may have (the normalisation shift 15 + k,
// k <= 16, stays within rounding_divide_by_pot's 31).
inline constexpr int64_t kQSoftmaxMaxAxis = 32768;

struct QSoftmax {
  QuantizedMultiplier to_arg;  // scale_x * 4096: a logit difference to Q4.12
};

// GENERATION TIME ONLY: the parameters for logits of scale `scale_x`.
inline QSoftmax q_softmax_params(double scale_x) { return {quantize_multiplier(scale_x * 4096.0)}; }

// One row of n logits x[i * x_stride], kept where keep is null or
// keep[i * keep_stride] != 0, into y[i * y_stride], as the header says. The
// normalisation: S = s32 * 2^k + low bits with s32 = S >> k in [2^30, 2^31)
// (the largest kept key alone gives e = 2^31 - 2, so S >= 2^30);
// r = floor(32767 * 2^46 / s32), in (2^30, 2^31); y_i =
// saturate(rounding_divide_by_pot(SRDHM(e_i, r), 15 + k)), double rounding
// as multiply_by_quantized_multiplier. n <= kQSoftmaxMaxAxis (the generator
// checks it; beyond, the shift clamps and the row is not normalised); n = 0
// writes nothing. y may be x (in place: x_i is read before y_i is written,
// and no earlier x_j after). Sum of a row's y is at most 32767 + n (each
// rounding adds < 1).
template <class T>
void q_softmax_row(int64_t n, const T* x, int64_t x_stride, const uint8_t* keep,
                   int64_t keep_stride, const QSoftmax& p, int16_t* y, int64_t y_stride) {
  if (n <= 0) return;
  auto kept = [&](int64_t i) { return keep == nullptr || keep[i * keep_stride] != 0; };
  bool any = false;
  int32_t max = 0;
  for (int64_t i = 0; i < n; ++i) {
    if (!kept(i)) continue;
    const int32_t v = x[i * x_stride];
    max = !any || v > max ? v : max;
    any = true;
  }
  // With no key kept every key counts, at difference 0: uniform weights.
  auto exp_of = [&](int64_t i) -> int32_t {
    if (!any) return q_exp_neg_q4_12(0);
    if (!kept(i)) return 0;
    return q_exp_neg_q4_12(
        multiply_by_quantized_multiplier(max - int32_t{x[i * x_stride]}, p.to_arg));
  };
  int64_t sum = 0;  // < 2^15 * 2^31
  for (int64_t i = 0; i < n; ++i) sum += exp_of(i);
  int32_t k = 0;
  while ((sum >> k) >= (int64_t{1} << 31)) ++k;
  const int64_t s32 = sum >> k;
  const int32_t r = static_cast<int32_t>((int64_t{32767} << 46) / s32);
  for (int64_t i = 0; i < n; ++i) {
    y[i * y_stride] = saturate_symmetric<int16_t>(
        rounding_divide_by_pot(saturating_rounding_doubling_high_mul(exp_of(i), r), 15 + k));
  }
}

// Softmax over the last axis of x viewed as [outer, axis]; mask null (all
// kept) or [outer, axis] with rows mask_row_stride apart (0: one mask row
// for every row); y [outer, axis] int16, scale 1 / 32767.
template <class T>
void q_softmax(int64_t outer, int64_t axis, const T* x, const uint8_t* mask,
               int64_t mask_row_stride, const QSoftmax& p, int16_t* y) {
  for (int64_t o = 0; o < outer; ++o) {
    q_softmax_row(axis, x + o * axis, 1, mask == nullptr ? nullptr : mask + o * mask_row_stride, 1,
                  p, y + o * axis, 1);
  }
}

}  // namespace i2x::kernels
