within COCrIP;
package Examples "Test models without inputs; each reproduces an analytic result (see modelica/README.md)"
end Examples;
