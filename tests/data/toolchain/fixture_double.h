/* fixture_double.h - see fixture_double.c. */
#ifndef FIXTURE_DOUBLE_H
#define FIXTURE_DOUBLE_H

float fx_scale_double(float x);

#endif /* FIXTURE_DOUBLE_H */
