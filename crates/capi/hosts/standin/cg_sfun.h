/* A stand-in for Simulink Coder's cg_sfun.h: the S-function's trailer outside MATLAB. */
