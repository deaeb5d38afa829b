within COCrIP;
package Components "Electrical, mechanical and signal components"
end Components;
