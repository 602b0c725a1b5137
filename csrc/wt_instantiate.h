/* Instantiates a type template once per data type: define WT_TEMPLATE as the template's file
 * name (a string) and include this header.  The template sees TYPE and SUFFIX(name)
 * (name##_d for double, name##_f for float). */
#ifndef WT_TEMPLATE
#error "define WT_TEMPLATE before including wt_instantiate.h"
#endif

#define TYPE double
#define SUFFIX(name) name##_d
#include WT_TEMPLATE
#undef TYPE
#undef SUFFIX

#define TYPE float
#define SUFFIX(name) name##_f
#include WT_TEMPLATE
#undef TYPE
#undef SUFFIX

#undef WT_TEMPLATE
